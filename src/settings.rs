//! Settings written once: [`settings!`](crate::settings!) declares a struct
//! of settings — each field with its doc comment, type and default in one
//! place — and makes from it the struct, its `Default`, its serde form (the
//! run's `config.json`, the Python config) and [`Settings`], the list of its
//! fields that the command line turns into flags and `--help`. The library
//! stays free of the command-line parser: a field is described here as
//! plain text ([`Setting`]), and `cli` builds its flags from that.

/// What the text of a setting is: how the command line takes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// One value (a number).
    One,
    /// `true` or `false`; given alone, `true`.
    Switch,
    /// A comma-separated list.
    List,
    /// One of a list of names (the command line lists them).
    Choice,
}

/// One field of a settings struct, as text.
#[derive(Debug, Clone)]
pub struct Setting {
    /// The field's name, as the struct and `config.json` spell it.
    pub name: &'static str,
    /// The field's doc comment, one line of it per line.
    pub doc: &'static str,
    /// The default, written as it is typed.
    pub default: String,
    /// What its text is.
    pub kind: Kind,
    /// Whether a text is a value of the field (why not, if not).
    pub check: fn(&str) -> Result<(), String>,
    /// The names a [`Kind::Choice`] field takes (empty for the other kinds).
    pub choices: Vec<&'static str>,
}

/// A struct made by [`settings!`](crate::settings!): its fields as text, and
/// a field set from its text.
pub trait Settings: Default {
    /// Every field, in the struct's order.
    fn settings() -> Vec<Setting>;
    /// Sets the field `name` from `text` (as typed: lists comma-separated).
    fn set(&mut self, name: &str, text: &str) -> Result<(), String>;
}

/// A type a setting can have: read from and written as the text a user types.
pub trait Value: Sized {
    /// What its text is.
    const KIND: Kind;
    /// The value `text` stands for, or why it stands for none.
    fn parse(text: &str) -> Result<Self, String>;
    /// The value as it is typed.
    fn show(&self) -> String;
    /// The names a [`Kind::Choice`] value takes (none for the other kinds).
    fn choices() -> Vec<&'static str> {
        Vec::new()
    }
}

/// Numbers, as Rust writes and reads them.
macro_rules! numbers {
    ($($t:ty),*) => {$(
        impl Value for $t {
            const KIND: Kind = Kind::One;
            fn parse(text: &str) -> Result<Self, String> {
                text.parse().map_err(|e| format!("{e}"))
            }
            fn show(&self) -> String {
                self.to_string()
            }
        }
    )*};
}
numbers!(u64, usize, f64);

impl Value for bool {
    const KIND: Kind = Kind::Switch;
    fn parse(text: &str) -> Result<Self, String> {
        text.parse()
            .map_err(|_| format!("expected true or false, got '{text}'"))
    }
    fn show(&self) -> String {
        self.to_string()
    }
}

impl Value for Vec<usize> {
    const KIND: Kind = Kind::List;
    fn parse(text: &str) -> Result<Self, String> {
        text.split(',')
            .map(|w| w.parse().map_err(|e| format!("{e}")))
            .collect()
    }
    fn show(&self) -> String {
        let words: Vec<String> = self.iter().map(usize::to_string).collect();
        words.join(",")
    }
}

/// Whether a count setting is 0, its "off": such a setting is left out of
/// its serde form when off, so that files written before it existed and
/// files written with it off are the same (`#[serde(skip_serializing_if)]`).
pub fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The first of the named `values` that is not finite and at least 0 (a
/// refusal names it).
pub fn first_negative(values: &[(&'static str, f64)]) -> Option<&'static str> {
    values
        .iter()
        .find(|(_, v)| !(v.is_finite() && *v >= 0.0))
        .map(|(name, _)| *name)
}

/// Declares a struct of settings, each field once with its doc comment,
/// its type and its default (`pub name: Type = default,`), and makes the
/// struct (`Debug`, `Clone`, `PartialEq`, serde), its `Default` and its
/// [`Settings`] (the fields as text, for the command line). A field may
/// carry `#[serde(…)]` after its doc comment (how `config.json` files
/// written before it existed read).
#[macro_export]
macro_rules! settings {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $(#[serde($($serde:tt)*)])?
                pub $field:ident : $ty:ty = $default:expr,
            )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name {
            $(
                $(#[doc = $doc])*
                $(#[serde($($serde)*)])?
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            /// Each field's default as declared.
            fn default() -> Self {
                $name {
                    $($field: $default,)*
                }
            }
        }

        impl $crate::settings::Settings for $name {
            fn settings() -> Vec<$crate::settings::Setting> {
                let d = <$name as Default>::default();
                vec![$(
                    $crate::settings::Setting {
                        name: stringify!($field),
                        doc: concat!($($doc, "\n"),*),
                        default: $crate::settings::Value::show(&d.$field),
                        kind: <$ty as $crate::settings::Value>::KIND,
                        check: |text| {
                            <$ty as $crate::settings::Value>::parse(text).map(drop)
                        },
                        choices: <$ty as $crate::settings::Value>::choices(),
                    },
                )*]
            }

            fn set(&mut self, name: &str, text: &str) -> ::std::result::Result<(), ::std::string::String> {
                match name {
                    $(stringify!($field) => {
                        self.$field = $crate::settings::Value::parse(text)?;
                        Ok(())
                    })*
                    other => Err(format!("no setting `{other}`")),
                }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::settings! {
        /// Two settings.
        pub struct Two {
            /// A width.
            /// Second line.
            pub width: usize = 3,
            /// Layers.
            #[serde(default)]
            pub layers: Vec<usize> = vec![64, 32],
        }
    }

    #[test]
    fn a_field_is_described_and_set_from_its_text() {
        let s = Two::settings();
        assert_eq!(s[0].name, "width");
        assert_eq!(s[0].doc, " A width.\n Second line.\n");
        assert_eq!(s[0].default, "3");
        assert_eq!(s[1].default, "64,32");
        assert_eq!(s[1].kind, Kind::List);
        assert!((s[0].check)("x").is_err());
        let mut two = Two::default();
        two.set("layers", "8,9").unwrap();
        two.set("width", "4").unwrap();
        assert_eq!(
            two,
            Two {
                width: 4,
                layers: vec![8, 9]
            }
        );
        assert!(two.set("depth", "1").is_err());
        // A field marked `serde(default)` may be missing from the JSON.
        let read: Two = serde_json::from_str(r#"{"width": 5}"#).unwrap();
        assert_eq!(read.layers, Vec::<usize>::new());
    }

    #[test]
    fn every_value_reads_back_as_shown() {
        for x in [3e-4, 1e-5, 0.995, 250_000.0] {
            assert_eq!(f64::parse(&x.show()).unwrap(), x);
        }
        assert_eq!(bool::parse("true"), Ok(true));
        assert!(bool::parse("yes").is_err());
        assert_eq!(
            first_negative(&[("a", 0.0), ("b", -1.0), ("c", f64::NAN)]),
            Some("b")
        );
        assert_eq!(first_negative(&[("a", 0.0), ("c", f64::NAN)]), Some("c"));
        assert_eq!(first_negative(&[("a", 1.0)]), None);
    }
}
