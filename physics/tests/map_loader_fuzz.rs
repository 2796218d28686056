//! The JSON map loader never panics, whatever it is handed: every shipped map
//! is truncated at many points, has bytes flipped and numbers replaced by
//! NaN, huge, negative or non-numeric values, and the loader must answer
//! `Ok` or an error naming a file, every time (SPEC section 4: a corrupt map
//! in `resources/` is an error, never a crash).

use std::collections::HashMap;
use std::panic::catch_unwind;

use spool_physics::engine::diesel::{DieselMaps, MapSet};

fn shipped() -> HashMap<&'static str, String> {
    let dir = spool_physics::engine::shipped_maps_dir();
    DieselMaps::FILES
        .iter()
        .map(|f| {
            (
                *f,
                std::fs::read_to_string(dir.join(f)).expect("shipped map"),
            )
        })
        .collect()
}

/// Loads the maps with `victim` replaced by `text`; panics are the failure.
fn load_with(maps: &HashMap<&'static str, String>, victim: &str, text: &str) {
    let result = catch_unwind(|| {
        DieselMaps::load(|name| {
            Ok(if name == victim {
                text.to_string()
            } else {
                maps[name].clone()
            })
        })
    });
    match result {
        Ok(Ok(_)) => {}
        Ok(Err(e)) => assert!(
            e.to_string().contains(victim) || e.to_string().contains(".json"),
            "error does not name the file: {e}"
        ),
        Err(_) => panic!("the loader panicked on a mutation of {victim}"),
    }
}

#[test]
fn mutated_maps_never_panic_and_errors_name_the_file() {
    let maps = shipped();
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let replacements = [
        "NaN", "1e400", "-1e9", "\"x\"", "null", "[]", "{}", "0", "-0.0",
    ];
    for (name, text) in &maps {
        let bytes = text.as_bytes();
        // Truncations.
        for _ in 0..40 {
            let cut = (next() as usize) % bytes.len().max(1);
            load_with(&maps, name, &String::from_utf8_lossy(&bytes[..cut]));
        }
        // Flipped bytes.
        for _ in 0..60 {
            let mut b = bytes.to_vec();
            let i = (next() as usize) % b.len();
            b[i] = (next() >> 3) as u8;
            load_with(&maps, name, &String::from_utf8_lossy(&b));
        }
        // A number replaced by something else.
        let numbers: Vec<usize> = text
            .char_indices()
            .filter(|(i, c)| {
                c.is_ascii_digit() && (*i == 0 || !text.as_bytes()[i - 1].is_ascii_digit())
            })
            .map(|(i, _)| i)
            .collect();
        for _ in 0..60 {
            let at = numbers[(next() as usize) % numbers.len()];
            let end = text[at..]
                .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                .map_or(text.len(), |e| at + e);
            let with = replacements[(next() as usize) % replacements.len()];
            load_with(
                &maps,
                name,
                &format!("{}{}{}", &text[..at], with, &text[end..]),
            );
        }
    }
}

#[test]
fn garbage_is_an_error_not_a_map() {
    let maps = shipped();
    for victim in DieselMaps::FILES {
        for garbage in ["", "{", "[1,2,3]", "{\"kind\": \"nope\"}", "\u{0}\u{1}"] {
            let r = DieselMaps::load(|name| {
                Ok(if name == victim {
                    garbage.to_string()
                } else {
                    maps[name].clone()
                })
            });
            let e = r.expect_err("garbage must not load");
            assert!(e.to_string().contains(victim), "{e}");
        }
    }
}
