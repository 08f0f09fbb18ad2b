//! The JSON Schemas of the run directory's files, generated from the types: what
//! `specs/run-format/` holds (`just schemas` writes it; a test checks it is current).
use schemars::{schema_for, Schema};

/// The folder of the checked-in schemas, from the repository's top.
pub const DIR: &str = "specs/run-format";

/// Each file's schema: (file name under [`DIR`], schema).
pub fn all() -> Vec<(&'static str, Schema)> {
    vec![
        ("report.schema.json", schema_for!(crate::Report)),
        ("trace.schema.json", schema_for!(crate::WireByte)),
        ("frames.schema.json", schema_for!(crate::Frame)),
        ("log.schema.json", schema_for!(crate::log::Entry)),
    ]
}

/// `schema` as the checked-in file holds it.
pub fn text(schema: &Schema) -> String {
    let mut s = serde_json::to_string_pretty(schema).expect("a schema serialises");
    s.push('\n');
    s
}
