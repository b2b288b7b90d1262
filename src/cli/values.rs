//! Option values the shells complete: a value parser that names the values an option takes
//! (clap's possible values, which the completion scripts offer) while parsing with the
//! option's own function (its aliases, its message), and the completion scripts themselves,
//! with camera devices completed from `/dev/video*` instead of any file name.

use clap::builder::{PossibleValue, TypedValueParser};
use clap_complete::Shell;

/// A parser for an option whose values are `names` (offered by completion); `parse` decides
/// (it may take aliases or, for a free-form option such as `--log`, anything).
#[derive(Clone)]
pub struct Named<T: Clone + Send + Sync + 'static> {
    names: Vec<&'static str>,
    parse: fn(&str) -> Result<T, String>,
}

impl<T: Clone + Send + Sync + 'static> Named<T> {
    pub fn new(
        names: impl IntoIterator<Item = &'static str>,
        parse: fn(&str) -> Result<T, String>,
    ) -> Self {
        Named {
            names: names.into_iter().collect(),
            parse,
        }
    }
}

impl<T: Clone + Send + Sync + 'static> TypedValueParser for Named<T> {
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<T, clap::Error> {
        let text = value.to_str().ok_or_else(|| {
            clap::Error::raw(
                clap::error::ErrorKind::InvalidUtf8,
                "the value is not UTF-8\n",
            )
            .with_cmd(cmd)
        })?;
        (self.parse)(text).map_err(|why| {
            let name = arg.map_or(String::new(), |a| format!("--{}: ", a.get_id()));
            clap::Error::raw(
                clap::error::ErrorKind::InvalidValue,
                format!("{name}{why}\n"),
            )
            .with_cmd(cmd)
        })
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(self.names.iter().map(|n| PossibleValue::new(*n))))
    }
}

/// The completion script for `shell`: clap_complete's, with `--device`'s value completed
/// from the video device nodes present when the user presses Tab.
pub fn script(shell: Shell, cmd: &mut clap::Command) -> Vec<u8> {
    let mut out = Vec::new();
    clap_complete::generate(shell, cmd, "camscroll", &mut out);
    let text = String::from_utf8(out).expect("completion scripts are UTF-8");
    devices_completed(shell, &text).into_bytes()
}

/// `--device`'s file-name completion, narrowed to `/dev/video*`.
fn devices_completed(shell: Shell, text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 256);
    let mut in_device = false;
    for line in text.split_inclusive('\n') {
        let mut line = line.to_string();
        match shell {
            // The case arm `--device)` completes with compgen -f on its next lines.
            Shell::Bash => {
                if line.trim_start().starts_with("--device)") {
                    in_device = true;
                } else if in_device && line.contains("compgen -f") {
                    line = line.replace(
                        "compgen -f \"${cur}\"",
                        "compgen -G \"${cur:-/dev/video}*\" | grep '^/dev/video'",
                    );
                    in_device = false;
                }
            }
            Shell::Zsh if line.contains("--device=[") => {
                line = line.replace(":_files'", ":_path_files -g \"/dev/video*\"'");
            }
            Shell::Fish if line.contains("-l device ") => {
                line = line.replace(" -r -F", " -r -f -a \"(ls /dev/video* 2>/dev/null)\"");
            }
            _ => {}
        }
        out.push_str(&line);
    }
    out
}
