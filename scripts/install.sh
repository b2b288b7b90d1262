#!/usr/bin/env bash
# Installs camscroll from this checkout on a distribution without the .deb (scripts/package.sh):
# the binary (stripped), the systemd units with ExecStart pointing at it, the sysusers.d file
# for the group camscroll, the config (never over an existing one), the man pages, the bash, zsh
# and fish completions, the docs and examples (with the uinput udev rule and drop-in, to be
# installed by hand where wanted). Enables and starts nothing.
# Every file it writes is listed in PREFIX/share/camscroll/install-manifest; --uninstall
# removes exactly those (the config only if unchanged) and the directories it made.
#
# Usage: [PREFIX=/usr/local] [SYSCONFDIR=/etc] [DESTDIR=] scripts/install.sh [--no-build]
#        [PREFIX=...] [DESTDIR=...] scripts/install.sh --uninstall
#   --no-build  use target/release/camscroll and the xtask binary as they are
set -euo pipefail
cd "$(dirname "$0")/.."
PREFIX=${PREFIX:-/usr/local}
SYSCONFDIR=${SYSCONFDIR:-/etc}
DESTDIR=${DESTDIR:-}
mode=install
build=yes
for arg in "$@"; do
  case "$arg" in
    --uninstall) mode=uninstall ;;
    --no-build) build=no ;;
    *) echo "usage: scripts/install.sh [--no-build | --uninstall]" >&2; exit 2 ;;
  esac
done
case "$PREFIX$SYSCONFDIR" in
  *[[:space:]]*) echo "install: PREFIX and SYSCONFDIR must not contain spaces" >&2; exit 2 ;;
esac
manifest_path="$PREFIX/share/camscroll/install-manifest"
manifest="$DESTDIR$manifest_path"
# systemd is told about the new or removed files only on the live system.
live=no
[ -z "$DESTDIR" ] && [ "$(id -u)" -eq 0 ] && [ -d /run/systemd/system ] && live=yes

# The manifest: "file SHA256 PATH", "config SHA256 PATH" (removed only if unchanged) and
# "dir - PATH" (made by the install, removed if empty), paths without DESTDIR.
entries=()
made_dir() { # DIR: makes DIR and its missing parents, recording the ones it made
  local d=$1 missing=()
  while [ ! -d "$DESTDIR$d" ]; do missing=("$d" "${missing[@]}"); d=$(dirname "$d"); done
  for d in "${missing[@]}"; do mkdir -m 0755 "$DESTDIR$d"; entries+=("dir - $d"); done
}
put() { # MODE SRC DEST [config]: installs SRC as DEST
  made_dir "$(dirname "$3")"
  install -m "$1" "$2" "$DESTDIR$3"
  entries+=("${4:-file} $(sha256sum < "$DESTDIR$3" | cut -d' ' -f1) $3")
}
# The shipped units name /usr/bin/camscroll, /etc/camscroll and /usr/share/doc/camscroll.
unit() { # SRC DEST
  local tmp
  tmp=$(mktemp)
  sed -e "s|/usr/bin/camscroll|$PREFIX/bin/camscroll|g" -e "s|/etc/camscroll/|$SYSCONFDIR/camscroll/|g" \
      -e "s|/usr/share/doc/camscroll/|$PREFIX/share/doc/camscroll/|g" "$1" > "$tmp"
  put 0644 "$tmp" "$2"
  rm -f "$tmp"
}

uninstall() {
  [ -f "$manifest" ] || { echo "install: no manifest at $manifest: nothing to uninstall" >&2; exit 1; }
  if [ "$live" = yes ]; then
    systemctl disable --now camscroll.socket camscroll.service >/dev/null 2>&1 || true
  fi
  local kind sum path dirs=()
  while read -r kind sum path; do
    case "$kind" in
      file) rm -f "$DESTDIR$path" ;;
      config)
        if [ -f "$DESTDIR$path" ] && [ "$(sha256sum < "$DESTDIR$path" | cut -d' ' -f1)" != "$sum" ]; then
          echo "install: keeping $DESTDIR$path: it was changed since the install" >&2
        else
          rm -f "$DESTDIR$path"
        fi ;;
      dir) dirs=("$path" "${dirs[@]}") ;;
    esac
  done < "$manifest"
  rm -f "$manifest"
  for d in "${dirs[@]}"; do rmdir "$DESTDIR$d" 2>/dev/null || true; done
  if [ "$live" = yes ]; then systemctl daemon-reload; fi
  echo "install: removed camscroll from $DESTDIR$PREFIX (the group camscroll is kept: groupdel camscroll removes it)" >&2
}

if [ "$mode" = uninstall ]; then
  uninstall
  exit 0
fi

[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
if [ "$build" = yes ]; then
  cargo build --release --locked
  cargo build --release --locked -p xtask
fi
bin=target/release/camscroll
xtask=target/release/xtask
for f in "$bin" "$xtask"; do
  [ -x "$f" ] || { echo "install: $f is missing (run without --no-build)" >&2; exit 1; }
done
gen=$(mktemp -d)
trap 'rm -rf "$gen"' EXIT
"$xtask" man "$gen/man" >/dev/null
"$xtask" completions "$gen/completions" >/dev/null
strip --strip-unneeded -o "$gen/camscroll" "$bin"

# Over an earlier install: its files go (this one may not have them all); its directories and
# its config (if still there) stay recorded as this install's.
old_config=""
if [ -f "$manifest" ]; then
  old_config=$(awk '$1 == "config"' "$manifest")
  while read -r kind sum path; do
    case "$kind" in
      file) rm -f "$DESTDIR$path" ;;
      dir) if [ -d "$DESTDIR$path" ]; then entries+=("dir - $path"); fi ;;
    esac
  done < "$manifest"
fi

put 0755 "$gen/camscroll" "$PREFIX/bin/camscroll"
for u in camscroll.service camscroll.socket; do
  unit "systemd/$u" "$PREFIX/lib/systemd/system/$u"
done
for u in camscroll.service camscroll.socket camscroll-wheel.service; do
  unit "systemd/user/$u" "$PREFIX/lib/systemd/user/$u"
done
put 0644 systemd/camscroll.sysusers.conf "$PREFIX/lib/sysusers.d/camscroll.conf"
config="$SYSCONFDIR/camscroll/camscroll.toml"
if [ -e "$DESTDIR$config" ]; then
  if [ -n "$old_config" ]; then
    entries+=("$old_config")
  else
    echo "install: keeping the existing $DESTDIR$config" >&2
  fi
else
  put 0644 config/camscroll.toml "$config" config
fi
for page in "$gen"/man/man*/*; do
  section=$(basename "$(dirname "$page")")
  gzip -9n < "$page" > "$page.gz"
  put 0644 "$page.gz" "$PREFIX/share/man/$section/$(basename "$page").gz"
done
put 0644 "$gen/completions/bash/camscroll" "$PREFIX/share/bash-completion/completions/camscroll"
put 0644 "$gen/completions/zsh/_camscroll" "$PREFIX/share/zsh/site-functions/_camscroll"
put 0644 "$gen/completions/fish/camscroll.fish" "$PREFIX/share/fish/vendor_completions.d/camscroll.fish"
doc="$PREFIX/share/doc/camscroll"
put 0644 README.md "$doc/README.md"
put 0644 docs/protocol.md "$doc/protocol.md"
# The README's links: docs/*.md beside it, as in the repository.
for f in docs/install.md docs/cameras.md docs/usability.md docs/wheel.md docs/testing.md docs/protocol.md; do
  put 0644 "$f" "$doc/$f"
done
for f in examples/client.py examples/client.rs examples/socat.sh config/camscroll.toml \
         systemd/70-camscroll-uinput.rules systemd/70-camscroll-uinput-uaccess.rules \
         systemd/camscroll-uinput.conf; do
  put 0644 "$f" "$doc/examples/$(basename "$f")"
done
made_dir "$(dirname "$manifest_path")"
printf '%s\n' "${entries[@]}" > "$manifest"

if [ "$live" = yes ]; then
  systemd-sysusers "$PREFIX/lib/sysusers.d/camscroll.conf"
  systemctl daemon-reload
fi
echo "install: camscroll installed in $DESTDIR$PREFIX (manifest: $manifest); nothing enabled:" >&2
echo "  systemctl --user enable --now camscroll.socket   # or, for the system: systemctl enable --now camscroll.socket" >&2
