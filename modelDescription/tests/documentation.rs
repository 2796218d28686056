//! Every FMU's documentation page: well-formed, with an Equations section
//! that holds every equation number the rest of the page cites.

use quick_xml::Reader;
use quick_xml::events::Event;
use spool_fmi::model::ModelInfo;
use std::collections::BTreeSet;

fn models() -> Vec<&'static ModelInfo> {
    let mut m = fmu_engine::models();
    m.extend(fmu_driveline::models());
    m.extend(fmu_manifold::models());
    m.extend(fmu_trivial::models());
    m
}

/// A leading number of `s` and the text after it.
fn number(s: &str) -> Option<(u16, &str)> {
    let end = s.find(|c: char| !c.is_ascii_digit()).unwrap_or(s.len());
    s[..end].parse().ok().map(|n| (n, &s[end..]))
}

/// The equation numbers `text` cites as "eq. N" or "eqs. N-M, K, ...".
fn cited(text: &str) -> BTreeSet<u16> {
    let mut out = BTreeSet::new();
    for (i, _) in text.match_indices("eq") {
        let rest = &text[i..];
        let Some(list) = rest
            .strip_prefix("eqs. ")
            .or_else(|| rest.strip_prefix("eq. "))
        else {
            continue;
        };
        // items "N" or "N-M", separated by ", "
        let mut s = list;
        while let Some((a, after)) = number(s) {
            let (b, after) = match after.strip_prefix('-').and_then(number) {
                Some((b, after)) => (b, after),
                None => (a, after),
            };
            out.extend(a..=b);
            match after.strip_prefix(", ") {
                Some(next) if next.starts_with(|c: char| c.is_ascii_digit()) => s = next,
                _ => break,
            }
        }
    }
    out
}

/// The page split into the Equations section and everything else.
fn split(page: &str) -> (&str, String) {
    let start = page
        .find("<h2 id=\"equations\">")
        .expect("an Equations section");
    let end = start + page[start + 1..].find("<h2").expect("a section after it") + 1;
    (
        &page[start..end],
        format!("{}{}", &page[..start], &page[end..]),
    )
}

/// Parses the page as XML: every element closed, in order.
fn check_well_formed(id: &str, page: &str) {
    let mut reader = Reader::from_str(page);
    let mut depth = 0i32;
    loop {
        match reader.read_event() {
            Ok(Event::Start(_)) => depth += 1,
            Ok(Event::End(_)) => depth -= 1,
            Ok(Event::Eof) => break,
            Ok(_) => {}
            Err(e) => panic!(
                "{id}: documentation is not well-formed at byte {}: {e}",
                reader.buffer_position()
            ),
        }
    }
    assert_eq!(depth, 0, "{id}: unclosed elements");
}

#[test]
fn every_page_has_its_equations_and_every_cited_number() {
    for info in models() {
        let id = info.identifier;
        let page = spool_model_description::documentation_html(info, "test").unwrap();
        check_well_formed(id, &page);
        let (equations, rest) = split(&page);
        assert!(equations.contains("<h3>"), "{id}: empty Equations section");
        let missing: Vec<u16> = cited(&rest)
            .difference(&cited(equations))
            .copied()
            .collect();
        assert!(
            missing.is_empty(),
            "{id}: the page cites eqs. {missing:?} that its Equations section does not write"
        );
    }
}

#[test]
fn the_engines_cite_the_equations_they_integrate() {
    let page = |m: &ModelInfo| spool_model_description::documentation_html(m, "test").unwrap();
    let engines = fmu_engine::models();
    let gas = engines
        .iter()
        .find(|m| m.identifier == "GasEngine")
        .unwrap();
    let gas_page = page(gas);
    let (eqs, _) = split(&gas_page);
    let have = cited(eqs);
    for n in [9, 14, 17, 18, 19, 20, 26, 27, 28, 29, 30, 31, 32, 33] {
        assert!(have.contains(&n), "GasEngine lacks eq. {n}");
    }
    assert!(eqs.contains("Wastegate") && eqs.contains("addition"));
}

#[test]
fn citations_parse() {
    let c = cited("eqs. 9-11, 66 and eq. 28; (eqs. 26-27); eq. 40)");
    assert_eq!(
        c.into_iter().collect::<Vec<_>>(),
        [9, 10, 11, 26, 27, 28, 40, 66]
    );
}

#[test]
fn a_model_without_equations_is_refused() {
    assert!(spool_model_description::equations::equations_html("Nobody").is_err());
}
