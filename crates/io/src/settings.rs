//! Settings files whose file fields belong to the reader: [`SettingsFile`] reads the
//! fields that name files ([`FileFields`]) out of the same RON struct as a library's
//! settings, so that the library's settings hold no path and a file reads as it
//! always did (`(unit: "units/design.ron", seed: 2017, …)`). RON cannot read
//! `#[serde(flatten)]` from struct syntax; this takes the file fields out as they are
//! met and hands every other field to the settings' own deserializer (its defaults,
//! its unknown-field errors at their line and column).
//!
//! ```
//! use gyrowheel_io::settings::SettingsFile;
//! #[derive(Debug, Default, serde::Deserialize)]
//! #[serde(default, deny_unknown_fields)]
//! struct Study {
//!     seed: u64,
//! }
//! #[derive(Debug, Default)]
//! struct Files {
//!     unit: std::path::PathBuf,
//! }
//! gyrowheel_io::file_fields!(Files, unit);
//! let f: SettingsFile<Files, Study> =
//!     gyrowheel_io::text::from_ron(r#"(seed: 3, unit: "units/u.ron")"#).unwrap();
//! assert_eq!((f.settings.seed, f.files.unit.to_str()), (3, Some("units/u.ron")));
//! ```
#[doc(hidden)]
pub use serde as __serde;

/// The files a settings file names, beside the study's own settings: the command line
/// reads them (relative to the file, [`resolve`]), loads them and passes what they hold
/// in the study's inputs, so that the library settings carry no path.
pub trait FileFields: Default {
    /// The fields that name files.
    const FIELDS: &'static [&'static str];
    /// Reads the value of the file field `field` (one of [`Self::FIELDS`]).
    fn read<'de, A: serde::de::MapAccess<'de>>(
        &mut self,
        field: &'static str,
        map: &mut A,
    ) -> Result<(), A::Error>;
}

/// A settings file: the study's settings `S` with the file fields `F` written among
/// them, in one RON struct (`(unit: "units/design.ron", seed: 2017, …)`): the file
/// fields are taken out as they are met, every other field goes to `S` (its own
/// defaults and unknown-field errors), so that a file reads as it always did.
#[derive(Debug, Clone, Default)]
pub struct SettingsFile<F, S> {
    /// The files the settings name, as written.
    pub files: F,
    /// The study's settings.
    pub settings: S,
}

impl<'de, F: FileFields, S: serde::Deserialize<'de>> serde::Deserialize<'de>
    for SettingsFile<F, S>
{
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit<F, S>(std::marker::PhantomData<(F, S)>);
        impl<'de, F: FileFields, S: serde::Deserialize<'de>> serde::de::Visitor<'de> for Visit<F, S> {
            type Value = SettingsFile<F, S>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "the settings struct `{}`", settings_name::<S>())
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<Self::Value, A::Error> {
                let mut files = F::default();
                let settings =
                    S::deserialize(serde::de::value::MapAccessDeserializer::new(Rest {
                        map,
                        files: &mut files,
                        seen: Vec::new(),
                    }))?;
                Ok(SettingsFile { files, settings })
            }
        }
        d.deserialize_struct(settings_name::<S>(), &[], Visit(std::marker::PhantomData))
    }
}

/// The name of the settings struct `S` (as a RON file may write it before its fields).
fn settings_name<S>() -> &'static str {
    let full = std::any::type_name::<S>();
    full.rsplit("::").next().unwrap_or(full)
}

/// The fields of a settings struct without its file fields (which it stores in `files`).
struct Rest<'f, A, F> {
    map: A,
    files: &'f mut F,
    seen: Vec<&'static str>,
}

impl<'de, A: serde::de::MapAccess<'de>, F: FileFields> serde::de::MapAccess<'de>
    for Rest<'_, A, F>
{
    type Error = A::Error;

    fn next_key_seed<K: serde::de::DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, A::Error> {
        use serde::de::Error as _;
        loop {
            let Some(key) = self.map.next_key::<String>()? else {
                return Ok(None);
            };
            match F::FIELDS.iter().find(|f| **f == key) {
                Some(&field) => {
                    if self.seen.contains(&field) {
                        return Err(A::Error::duplicate_field(field));
                    }
                    self.seen.push(field);
                    self.files.read(field, &mut self.map)?;
                }
                None => {
                    return seed
                        .deserialize(serde::de::value::StringDeserializer::<A::Error>::new(key))
                        .map(Some)
                }
            }
        }
    }

    fn next_value_seed<V: serde::de::DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, A::Error> {
        self.map.next_value_seed(seed)
    }
}

/// Implements [`FileFields`] for a struct of file fields (each `Deserialize`):
/// `file_fields!(Type, field…)`.
#[macro_export]
macro_rules! file_fields {
    ($t:ty, $($f:ident),+) => {
        impl $crate::settings::FileFields for $t {
            const FIELDS: &'static [&'static str] = &[$(stringify!($f)),+];
            fn read<'de, A: $crate::settings::__serde::de::MapAccess<'de>>(
                &mut self,
                field: &'static str,
                map: &mut A,
            ) -> ::core::result::Result<(), A::Error> {
                $(if field == stringify!($f) {
                    self.$f = map.next_value()?;
                })+
                Ok(())
            }
        }
    };
}
