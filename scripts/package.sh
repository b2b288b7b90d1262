#!/usr/bin/env bash
# Builds the Debian package target/debian/camscroll_<version>-1_<arch>.deb, and its debug
# symbols as target/debian/camscroll-dbgsym_<version>-1_<arch>.ddeb, with cargo-deb
# ([package.metadata.deb] in Cargo.toml). First generates under target/assets/ what the
# package ships besides the repository's files: the man pages and the bash, zsh and fish
# completions (the xtask crate, from the clap definitions, config/camscroll.toml and
# docs/protocol.md), the sysusers.d file under its installed name, and the changelog.
# Usage: scripts/package.sh [--check]
#   --check  then runs lintian on both packages and fails on any error (warnings are printed),
#            the xtask crate's tests, systemd-analyze verify of the wheel's user unit, and
#            scripts/install.sh into a DESTDIR and back out.
set -euo pipefail
cd "$(dirname "$0")/.."
check=no
case "${1:-}" in
  --check) check=yes ;;
  "") ;;
  *) echo "usage: scripts/package.sh [--check]" >&2; exit 2 ;;
esac
[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"

# cargo-deb, pinned (3.8.0 builds with Rust 1.85 or newer).
cargo_deb_version=3.8.0
if ! cargo deb --version 2>/dev/null | grep -qw "$cargo_deb_version"; then
  echo "package: installing cargo-deb $cargo_deb_version" >&2
  cargo install cargo-deb --version "$cargo_deb_version" --locked
fi

# Reproducible dates (the man pages', the changelog's): the last commit's.
SOURCE_DATE_EPOCH=${SOURCE_DATE_EPOCH:-$(git log -1 --format=%ct 2>/dev/null || date +%s)}
export SOURCE_DATE_EPOCH
version=$(awk -F'"' '/^\[package\]/ {p = 1; next} /^\[/ {p = 0} p && /^version *=/ {print $2; exit}' Cargo.toml)
[ -n "$version" ] || { echo "package: no version in Cargo.toml" >&2; exit 1; }

assets=target/assets
rm -rf "$assets"
mkdir -p "$assets/sysusers.d"
# xtask is a member of the workspace (not a default one): built on the library cargo built.
xtask=(cargo run --release --locked --quiet -p xtask --)
"${xtask[@]}" man "$assets/man" >/dev/null
"${xtask[@]}" completions "$assets/completions" >/dev/null
# cargo-deb names the sysusers file after its source; systemd-sysusers is given that name.
install -m 0644 systemd/camscroll.sysusers.conf "$assets/sysusers.d/camscroll.conf"
commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
cat > "$assets/changelog" <<EOF
camscroll ($version-1) unstable; urgency=medium

  * camscroll $version, built from commit $commit: the repository's history
    is the changelog.

 -- $(awk -F'"' '/^maintainer *=/ {print $2; exit}' Cargo.toml)  $(date -u -R -d "@$SOURCE_DATE_EPOCH")
EOF

# Build (cargo build --release), strip, move the debug info into the -dbgsym package.
cargo deb --locked --dbgsym --deb-revision 1
deb=target/debian/camscroll_${version}-1_$(dpkg --print-architecture).deb
ddeb=target/debian/camscroll-dbgsym_${version}-1_$(dpkg --print-architecture).ddeb
[ -f "$deb" ] && [ -f "$ddeb" ] || { echo "package: $deb or $ddeb was not made" >&2; exit 1; }

# cargo-deb's -dbgsym package made like debhelper's: Priority optional (not the obsolete
# extra), Depends on the very version of camscroll (not Recommends), and its doc directory a
# symlink to camscroll's (copyright, changelog).
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
dpkg-deb -R "$ddeb" "$tmp/dbgsym"
sed -i -e 's/^Priority: extra$/Priority: optional/' -e 's/^Recommends: camscroll /Depends: camscroll /' \
  "$tmp/dbgsym/DEBIAN/control"
mkdir -p "$tmp/dbgsym/usr/share/doc"
ln -s camscroll "$tmp/dbgsym/usr/share/doc/camscroll-dbgsym"
dpkg-deb --root-owner-group -Zxz -b "$tmp/dbgsym" "$ddeb" >/dev/null
ls -l "$deb" "$ddeb" >&2

if [ "$check" = yes ]; then
  command -v lintian >/dev/null || { echo "package: lintian is missing (scripts/setup.sh installs it)" >&2; exit 1; }
  echo "== lintian $deb $ddeb" >&2
  # Exit status 1 on any error tag (--fail-on error); warnings and infos are shown. Kept:
  # W initial-upload-closes-no-bugs (no Debian ITP bug: the package is not for Debian's archive);
  # I hardening-no-fortify-functions (Rust code calls no fortifiable libc function);
  # I no-md5sums-control-file (cargo-deb writes none; dpkg records the sums at install);
  # I package-supports-alternative-init-but-no-init.d-script (a socket-activated systemd
  #   service: there is no sysvinit equivalent).
  lintian --fail-on error --display-info "$deb" "$ddeb"
  echo "== xtask's tests: the pages render without a warning, bash loads the completion" >&2
  cargo test --release --locked --quiet -p xtask
  echo "== systemd-analyze verify of the wheel's user unit" >&2
  # (tests/it verifies the other units.) Any output is a finding; ExecStart must exist.
  mkdir "$tmp/units" "$tmp/run"
  sed "s|/usr/bin/camscroll|$PWD/target/release/camscroll|" systemd/user/camscroll-wheel.service \
    > "$tmp/units/camscroll-wheel.service"
  found=$(XDG_RUNTIME_DIR="$tmp/run" systemd-analyze --user verify --man=no "$tmp/units/camscroll-wheel.service" 2>&1) \
    && [ -z "$found" ] || { echo "package: camscroll-wheel.service: $found" >&2; exit 1; }
  echo "== scripts/install.sh into a DESTDIR, then --uninstall" >&2
  mkdir "$tmp/dest"
  DESTDIR="$tmp/dest" scripts/install.sh --no-build 2>/dev/null
  [ -x "$tmp/dest/usr/local/bin/camscroll" ] && [ -f "$tmp/dest/etc/camscroll/camscroll.toml" ] \
    || { echo "package: scripts/install.sh did not install" >&2; exit 1; }
  DESTDIR="$tmp/dest" scripts/install.sh --uninstall 2>/dev/null
  left=$(find "$tmp/dest" -mindepth 1)
  [ -z "$left" ] || { echo "package: scripts/install.sh --uninstall left: $left" >&2; exit 1; }
fi
