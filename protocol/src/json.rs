//! JSON input that says each thing once: an object that gives a key twice is refused (serde
//! would keep the last one silently, so `{"mrac.gamma": "bogus", "mrac.gamma": 0.0005}` would
//! pass a check that reads the first).

use std::collections::BTreeSet;
use std::fmt;

use serde::de::{DeserializeOwned, DeserializeSeed, Error as _, MapAccess, SeqAccess, Visitor};

/// Checks that no object anywhere in `text` gives a key more than once (and that `text` is
/// JSON at all).
///
/// # Errors
/// The parser's message, naming the repeated key and where it is.
pub fn check_unique_keys(text: &[u8]) -> Result<(), serde_json::Error> {
    let mut de = serde_json::Deserializer::from_slice(text);
    UniqueKeys.deserialize(&mut de)?;
    de.end()
}

/// Parses `text` into `T` after [`check_unique_keys`].
///
/// # Errors
/// A repeated key, or anything serde refuses.
pub fn from_str_unique<T: DeserializeOwned>(text: &str) -> Result<T, serde_json::Error> {
    check_unique_keys(text.as_bytes())?;
    serde_json::from_str(text)
}

/// Walks one JSON value, refusing repeated keys.
#[derive(Clone, Copy)]
struct UniqueKeys;

impl<'de> DeserializeSeed<'de> for UniqueKeys {
    type Value = ();

    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for UniqueKeys {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        Ok(())
    }

    fn visit_i64<E>(self, _: i64) -> Result<(), E> {
        Ok(())
    }

    fn visit_u64<E>(self, _: u64) -> Result<(), E> {
        Ok(())
    }

    fn visit_f64<E>(self, _: f64) -> Result<(), E> {
        Ok(())
    }

    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        Ok(())
    }

    fn visit_unit<E>(self) -> Result<(), E> {
        Ok(())
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while seq.next_element_seed(self)?.is_some() {}
        Ok(())
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let mut keys = BTreeSet::new();
        while let Some(key) = map.next_key::<String>()? {
            if keys.contains(&key) {
                return Err(A::Error::custom(format!(
                    "key {key:?} is given more than once"
                )));
            }
            map.next_value_seed(self)?;
            keys.insert(key);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_given_twice_is_refused_by_name_at_any_depth() {
        let e = check_unique_keys(br#"{"mrac.gamma":"bogus","mrac.gamma":0.0005}"#).unwrap_err();
        assert!(
            e.to_string()
                .contains("\"mrac.gamma\" is given more than once"),
            "{e}"
        );
        let e = check_unique_keys(br#"{"a":[{"b":1},{"c":2,"c":3}]}"#).unwrap_err();
        assert!(e.to_string().contains("\"c\""), "{e}");
    }

    #[test]
    fn json_without_repeats_passes_and_bad_json_does_not() {
        check_unique_keys(br#"{"a":{"a":1},"b":[1,2.5,"x",null,true,{"a":2}]}"#).unwrap();
        assert!(check_unique_keys(b"{\"a\":1} trailing").is_err());
        assert!(check_unique_keys(b"{\"a\":").is_err());
        let v: std::collections::BTreeMap<String, u32> = from_str_unique(r#"{"x":1}"#).unwrap();
        assert_eq!(v["x"], 1);
    }
}
