//! One field of a value replaced while the value is deserialised: the
//! mechanics behind `--set PATH=VALUE` (the meaning of an override is in
//! `overrides`).
//!
//! [`splice`] deserialises a `T` from RON data (the canonical text of the
//! resolved spec) through a thin wrapper of the data's deserializer that
//! follows the dotted path down struct fields and enum payloads; at the
//! path, the field's own `Deserialize` reads the replacement RON text
//! instead of the data. So a replacement is parsed in the context of the
//! field's type, exactly as it would be in a spec file, and every other
//! field is read back as it was: the edit is on the value, no text is
//! edited.
//!
//! Why not `ron::Value`: it holds no enum. Parsing drops variant names
//! (`Td3((policy_delay: 3))` becomes a sequence of one map, `Episode` and
//! `Ddpg` both become `Unit`), and its deserializer has no enum support
//! (`into_rust` of any enum fails: "expected enum ..., found a unit value /
//! a sequence / a map"), while a spec has enums at eight places; ron has
//! no serialiser into a `Value` either. `serde_json::Value` keeps enums but
//! turns a non-finite f64 (which a spec may hold until it is validated)
//! into `null`. Deserialising straight from ron's own text keeps every f64
//! bit for bit, enums, options and tuples, as loading a spec does.
//!
//! A path may end at any field; it goes on only through a struct (or a
//! struct or newtype variant's payload), and through `Some` of the Options
//! the caller names (every other Option is a single value). A field the
//! data leaves out is at its default and can be set whole; a path into it
//! is refused as a path into a single value (`learner.algorithm` left out
//! while `Ddpg` is a unit variant then, so that is what it is; a
//! `target_learner` left out while `None` is the caller's to fill in first).

use serde::de::value::StringDeserializer;
use serde::de::{self, DeserializeSeed, Deserializer, EnumAccess, MapAccess, VariantAccess, Visitor};
use std::cell::RefCell;
use std::fmt;

/// Why a replacement could not be made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Refusal {
    /// The path leads nowhere; the message says where it stops.
    Path(String),
    /// The replacement does not parse as the field's type. `field` is
    /// where, as an error in a spec file names it (the field itself or a
    /// part of it, payloads under their variant's name:
    /// `learner.algorithm.Td3.policy_noise`).
    Value { field: String, message: String },
    /// The data itself did not deserialise (not the replacement's fault).
    Data(String),
}

/// `T` deserialised from the RON text `data`, with the field at `path`
/// (dotted, split) read from the RON text `value` instead. The path may go
/// through the Options at `options` (dotted paths) while they are `Some`.
pub(super) fn splice<T: de::DeserializeOwned>(data: &str, path: &[&str], options: &[&str], value: &str) -> Result<T, Refusal> {
    if path.is_empty() {
        return Err(Refusal::Path("empty field path".into()));
    }
    let edit = Edit { path, options, value, refusal: RefCell::new(None) };
    let mut track = serde_path_to_error::Track::new();
    let result = read_data(data, At { edit: &edit, depth: 0 }, &mut track);
    let refused = edit.refusal.into_inner();
    result.map_err(|e| match refused {
        Some(Refusal::Value { field, message }) if field.is_empty() => Refusal::Value { field: error_field(track, path), message },
        Some(refused) => refused,
        None => Refusal::Data(e),
    })
}

/// The data read through [`Splice`], and under a tracker of the path of
/// whatever fails, as loading a spec reports it.
fn read_data<'de, T: de::Deserialize<'de>>(data: &'de str, at: At<'de>, track: &mut serde_path_to_error::Track) -> Result<T, String> {
    let mut de = ron::Deserializer::from_str(data).map_err(|e| e.to_string())?;
    let t = T::deserialize(serde_path_to_error::Deserializer::new(Splice { de: &mut de, at }, track)).map_err(|e| e.to_string())?;
    de.end().map_err(|e| e.to_string())?;
    Ok(t)
}

/// The tracked path of a replacement that does not fit, or the path of
/// the field replaced where the tracker lost the way.
fn error_field(track: serde_path_to_error::Track, path: &[&str]) -> String {
    let tracked = track.path().to_string();
    if tracked == "." || tracked.contains('?') { path.join(".") } else { tracked }
}

/// The replacement, and the first refusal met while making it.
struct Edit<'de> {
    path: &'de [&'de str],
    /// The Options the path may go through (dotted paths).
    options: &'de [&'de str],
    value: &'de str,
    refusal: RefCell<Option<Refusal>>,
}

/// Where the deserialisation stands: `depth` segments of the path are
/// behind it, at least one is ahead.
#[derive(Clone, Copy)]
struct At<'de> {
    edit: &'de Edit<'de>,
    depth: usize,
}

impl<'de> At<'de> {
    fn segment(self) -> &'de str {
        self.edit.path[self.depth]
    }

    /// Whether the segment ahead is the last: its field is the one replaced.
    fn at_last(self) -> bool {
        self.depth + 1 == self.edit.path.len()
    }

    fn down(self) -> At<'de> {
        At { depth: self.depth + 1, ..self }
    }

    /// The path behind, as the user wrote it.
    fn here(self) -> String {
        self.edit.path[..self.depth].join(".")
    }

    /// Records `refusal` (the first one counts) and aborts the
    /// deserialisation with an error of its type.
    fn refuse<E: de::Error>(self, refusal: Refusal) -> E {
        let message = format!("{refusal:?}");
        self.edit.refusal.borrow_mut().get_or_insert(refusal);
        E::custom(message)
    }

    /// Whether the path may go on through the Option it stands at.
    fn through_option(self) -> bool {
        let here = self.here();
        self.edit.options.iter().any(|o| *o == here)
    }

    /// The path goes on below a value that has no fields.
    fn single_value<E: de::Error>(self) -> E {
        let here = self.here();
        self.refuse(Refusal::Path(format!("`{here}` is a single value, not a struct: set it whole, e.g. --set {here}=...")))
    }

    /// The segment ahead is none of `fields`.
    fn no_field<E: de::Error>(self, fields: &[&str]) -> E {
        let here = if self.depth == 0 { "the spec".to_string() } else { format!("`{}`", self.here()) };
        self.refuse(Refusal::Path(format!("{here} has no field `{}`; its fields are: {}", self.segment(), fields.join(", "))))
    }

    /// The replacement, read by `seed` (the replaced field's type). Where
    /// it does not fit is left to the tracker (an empty `field`, filled in
    /// by [`splice`]); text after a value that fits is the field's fault.
    fn read_value<S: DeserializeSeed<'de>, E: de::Error>(self, seed: S) -> Result<S::Value, E> {
        let mut de = ron::Deserializer::from_str(self.edit.value).map_err(|e| self.misfit(String::new(), e.code.to_string()))?;
        let value = seed.deserialize(&mut de).map_err(|e| self.misfit(String::new(), e.to_string()))?;
        de.end().map_err(|e| self.misfit(self.edit.path.join("."), e.to_string()))?;
        Ok(value)
    }

    fn misfit<E: de::Error>(self, field: String, message: String) -> E {
        self.refuse(Refusal::Value { field, message })
    }
}

/// The data's deserializer at a value the path goes through: a struct, or
/// an enum whose variant has fields.
struct Splice<'de, D> {
    de: D,
    at: At<'de>,
}

impl<'de, D: Deserializer<'de>> Deserializer<'de> for Splice<'de, D> {
    type Error = D::Error;

    fn deserialize_struct<V: Visitor<'de>>(self, name: &'static str, fields: &'static [&'static str], visitor: V) -> Result<V::Value, D::Error> {
        self.de.deserialize_struct(name, fields, Fields { visitor, at: self.at, fields })
    }

    fn deserialize_enum<V: Visitor<'de>>(self, name: &'static str, variants: &'static [&'static str], visitor: V) -> Result<V::Value, D::Error> {
        self.de.deserialize_enum(name, variants, Through { visitor, at: self.at })
    }

    /// An Option the caller names: the path goes on into `Some`'s value
    /// (at the same depth: `Some` is no segment of the path).
    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, D::Error> {
        if !self.at.through_option() {
            return Err(self.at.single_value());
        }
        self.de.deserialize_option(Through { visitor, at: self.at })
    }

    fn is_human_readable(&self) -> bool {
        self.de.is_human_readable()
    }

    /// Every other type is a single value: the path cannot go on.
    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, D::Error> {
        Err(self.at.single_value())
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct newtype_struct seq tuple
        tuple_struct map identifier ignored_any
    }
}

/// A value of the data read through [`Splice`] (the path goes on in it).
struct Deeper<'de, S> {
    seed: S,
    at: At<'de>,
}

impl<'de, S: DeserializeSeed<'de>> DeserializeSeed<'de> for Deeper<'de, S> {
    type Value = S::Value;

    fn deserialize<D: Deserializer<'de>>(self, de: D) -> Result<S::Value, D::Error> {
        self.seed.deserialize(Splice { de, at: self.at })
    }
}

/// A struct's visitor, handed the struct's fields through [`FieldMap`].
struct Fields<'de, V> {
    visitor: V,
    at: At<'de>,
    fields: &'static [&'static str],
}

impl<'de, V: Visitor<'de>> Visitor<'de> for Fields<'de, V> {
    type Value = V::Value;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        self.visitor.expecting(f)
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<V::Value, A::Error> {
        if !self.fields.contains(&self.at.segment()) {
            return Err(self.at.no_field(self.fields));
        }
        self.visitor.visit_map(FieldMap { map, at: self.at, target: Target::Ahead })
    }
}

/// Where the struct's reading stands with respect to the path's field.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Target {
    /// Not met yet.
    Ahead,
    /// Its key was just read, from the data.
    Current,
    /// Its key was just supplied, the data having left the field out.
    Supplied,
    /// Read.
    Behind,
}

/// The struct's fields as the data has them, but for the path's.
struct FieldMap<'de, A> {
    map: A,
    at: At<'de>,
    target: Target,
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for FieldMap<'de, A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, A::Error> {
        let key = match self.map.next_key::<Name>()? {
            Some(Name(key)) => {
                if key == self.at.segment() {
                    self.target = Target::Current;
                }
                key
            }
            None if self.target == Target::Ahead => {
                self.target = Target::Supplied;
                self.at.segment().to_string()
            }
            None => return Ok(None),
        };
        seed.deserialize(StringDeserializer::<A::Error>::new(key)).map(Some)
    }

    fn next_value_seed<S: DeserializeSeed<'de>>(&mut self, seed: S) -> Result<S::Value, A::Error> {
        let target = self.target;
        if matches!(target, Target::Current | Target::Supplied) {
            self.target = Target::Behind;
        }
        match target {
            Target::Ahead | Target::Behind => self.map.next_value_seed(seed),
            Target::Current if self.at.at_last() => {
                self.map.next_value::<de::IgnoredAny>()?;
                self.at.read_value(seed)
            }
            Target::Current => self.map.next_value_seed(Deeper { seed, at: self.at.down() }),
            Target::Supplied if self.at.at_last() => self.at.read_value(seed),
            Target::Supplied => Err(self.at.down().single_value()),
        }
    }
}

/// The visitor of an enum or an Option the path goes through: handed the
/// variant through [`Variant`], `Some`'s value through [`Splice`].
struct Through<'de, V> {
    visitor: V,
    at: At<'de>,
}

impl<'de, V: Visitor<'de>> Visitor<'de> for Through<'de, V> {
    type Value = V::Value;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        self.visitor.expecting(f)
    }

    fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<V::Value, A::Error> {
        self.visitor.visit_enum(Variant { data, at: self.at })
    }

    fn visit_some<D: Deserializer<'de>>(self, de: D) -> Result<V::Value, D::Error> {
        self.visitor.visit_some(Splice { de, at: self.at })
    }

    /// `None` has no fields to go on into.
    fn visit_none<E: de::Error>(self) -> Result<V::Value, E> {
        let here = self.at.here();
        Err(self.at.refuse(Refusal::Path(format!("`{here}` is None, which has no fields: set it whole, e.g. --set {here}=Some(...)"))))
    }
}

/// The data's variant; the path goes on into its payload, which it names
/// as it would the enum (`learner.algorithm.policy_delay` is a field of
/// `Td3`'s payload).
struct Variant<'de, A> {
    data: A,
    at: At<'de>,
}

impl<'de, A: EnumAccess<'de>> EnumAccess<'de> for Variant<'de, A> {
    type Error = A::Error;
    type Variant = Variant<'de, A::Variant>;

    fn variant_seed<S: DeserializeSeed<'de>>(self, seed: S) -> Result<(S::Value, Self::Variant), A::Error> {
        let (Name(name), data) = self.data.variant::<Name>()?;
        let value = seed.deserialize(StringDeserializer::<A::Error>::new(name))?;
        Ok((value, Variant { data, at: self.at }))
    }
}

impl<'de, A: VariantAccess<'de>> VariantAccess<'de> for Variant<'de, A> {
    type Error = A::Error;

    fn unit_variant(self) -> Result<(), A::Error> {
        Err(self.at.single_value())
    }

    fn newtype_variant_seed<S: DeserializeSeed<'de>>(self, seed: S) -> Result<S::Value, A::Error> {
        self.data.newtype_variant_seed(Deeper { seed, at: self.at })
    }

    fn tuple_variant<V: Visitor<'de>>(self, _: usize, _: V) -> Result<V::Value, A::Error> {
        Err(self.at.single_value())
    }

    fn struct_variant<V: Visitor<'de>>(self, fields: &'static [&'static str], visitor: V) -> Result<V::Value, A::Error> {
        self.data.struct_variant(fields, Fields { visitor, at: self.at, fields })
    }
}

/// A field or variant name as the data spells it (read as an identifier,
/// which is how ron writes both).
struct Name(String);

impl<'de> de::Deserialize<'de> for Name {
    fn deserialize<D: Deserializer<'de>>(de: D) -> Result<Name, D::Error> {
        de.deserialize_identifier(NameVisitor)
    }
}

struct NameVisitor;

impl Visitor<'_> for NameVisitor {
    type Value = Name;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a field or variant name")
    }

    fn visit_str<E: de::Error>(self, name: &str) -> Result<Name, E> {
        Ok(Name(name.to_string()))
    }
}
