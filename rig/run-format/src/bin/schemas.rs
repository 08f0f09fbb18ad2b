//! Writes the run directory's JSON Schemas into `specs/run-format/` (`just schemas`).
use std::path::Path;

fn main() -> std::process::ExitCode {
    let top = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = top.join(run_format::schema::DIR);
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("{}: {e}", dir.display());
        return std::process::ExitCode::FAILURE;
    }
    for (name, schema) in run_format::schema::all() {
        let path = dir.join(name);
        if let Err(e) = std::fs::write(&path, run_format::schema::text(&schema)) {
            eprintln!("{}: {e}", path.display());
            return std::process::ExitCode::FAILURE;
        }
        println!("wrote {}", path.display());
    }
    std::process::ExitCode::SUCCESS
}
