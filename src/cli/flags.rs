//! The flags of a settings struct ([`crate::settings`](mod@crate::settings)): one `--flag` per
//! field, its help the field's doc comment and its default the field's, so
//! a setting is written once, in the library, and its flag is made here.

use crate::error::Error;
use crate::settings::{Kind, Settings};
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Arg, ArgAction, ArgMatches, Command};

/// The settings `T` as flags under the `--help` heading `heading`.
#[derive(Debug, Clone, PartialEq)]
pub struct Flags<T>(pub T);

/// The `--help` heading of a settings struct's flags.
pub trait Heading {
    /// The heading.
    const HEADING: &'static str;
}

impl Heading for crate::ddpg::Hyper {
    const HEADING: &'static str = "Learner (DDPG hyperparameters)";
}

impl Heading for crate::train::Schedule {
    const HEADING: &'static str = "Schedule (length, validation, start states, restarts)";
}

/// A doc comment as clap's derive writes it into `--help`: its lines joined
/// by spaces, without the closing period.
fn help(doc: &str) -> String {
    let words: Vec<&str> = doc.lines().map(str::trim).collect();
    let mut text = words.join(" ").trim().to_string();
    if text.ends_with('.') && !text.ends_with("..") {
        text.pop();
    }
    text
}

impl<T: Settings + Heading> clap::Args for Flags<T> {
    fn augment_args(cmd: Command) -> Command {
        let mut cmd = cmd.next_help_heading(T::HEADING);
        for s in T::settings() {
            let check = s.check;
            let arg = Arg::new(s.name)
                .long(s.name.replace('_', "-"))
                .value_name(s.name.to_uppercase())
                .help(help(s.doc))
                .default_value(s.default);
            let arg = match s.kind {
                Kind::One => arg.value_parser(move |t: &str| check(t).map(|()| t.to_string())),
                Kind::List => arg
                    .value_delimiter(',')
                    .action(ArgAction::Append)
                    .value_parser(move |t: &str| check(t).map(|()| t.to_string())),
                Kind::Switch => arg
                    .num_args(0..=1)
                    .default_missing_value("true")
                    .action(ArgAction::Set)
                    .value_parser(PossibleValuesParser::new(["true", "false"])),
                Kind::Choice => arg.value_parser(PossibleValuesParser::new(
                    s.choices.iter().map(|&c| PossibleValue::new(c)),
                )),
            };
            cmd = cmd.arg(arg);
        }
        cmd
    }

    fn augment_args_for_update(cmd: Command) -> Command {
        Self::augment_args(cmd)
    }
}

impl<T: Settings> clap::FromArgMatches for Flags<T> {
    fn from_arg_matches(m: &ArgMatches) -> Result<Self, clap::Error> {
        let mut value = T::default();
        for s in T::settings() {
            // The defaults are the type's own: only what was typed is set.
            if m.value_source(s.name) != Some(clap::parser::ValueSource::CommandLine) {
                continue;
            }
            let words: Vec<&String> = m.get_many::<String>(s.name).into_iter().flatten().collect();
            let text = words
                .iter()
                .map(|w| w.as_str())
                .collect::<Vec<_>>()
                .join(",");
            value
                .set(s.name, &text)
                .map_err(|e| clap::Error::raw(clap::error::ErrorKind::InvalidValue, e))?;
        }
        Ok(Flags(value))
    }

    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> Result<(), clap::Error> {
        *self = Self::from_arg_matches(m)?;
        Ok(())
    }
}

/// `--task`'s parser: the library's task names ([`crate::env::Task::ALL`]),
/// listed by `--help` and checked by clap.
pub fn task_parser() -> impl clap::builder::TypedValueParser<Value = crate::env::Task> {
    use crate::env::Task;
    clap::builder::PossibleValuesParser::new(Task::ALL.map(Task::name))
        .map(|name| Task::from_name(&name).unwrap_or_default())
}

/// `--action`'s parser: the library's action modes ([`crate::env::ActionMode::ALL`]).
pub fn action_parser() -> impl clap::builder::TypedValueParser<Value = crate::env::ActionMode> {
    use crate::env::ActionMode;
    clap::builder::PossibleValuesParser::new(ActionMode::ALL.map(ActionMode::name))
        .map(|name| ActionMode::from_name(&name).unwrap_or_default())
}

/// The flag that sets the library's field `setting`, as clap derives a
/// flag from a field of `Args`: `--` and the name with `-` for `_`
/// (`eval_every` → `--eval-every`).
pub fn flag(setting: &str) -> String {
    format!("--{}", setting.replace('_', "-"))
}

/// `e` with the settings it names written as their flags ([`flag`]).
pub fn in_flags(e: Error) -> Error {
    e.rename_settings(flag)
}
