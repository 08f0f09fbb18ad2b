//! Rebuilds a run directory's reports until `rig report DIR` exists:
//! `cargo run -p rig-reports --example report -- DIR [--junit FILE]`.
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args_os().skip(1);
    let Some(dir) = args.next().map(PathBuf::from) else {
        eprintln!("usage: report DIR [--junit FILE]");
        return ExitCode::from(2);
    };
    let junit = match (args.next(), args.next()) {
        (Some(flag), Some(file)) if flag == "--junit" => Some(PathBuf::from(file)),
        (None, _) => None,
        _ => {
            eprintln!("usage: report DIR [--junit FILE]");
            return ExitCode::from(2);
        }
    };
    let result = rig_reports::write_all(&dir).and_then(|w| {
        println!("{}\n{}", w.vcd.display(), w.html.display());
        if let Some(file) = &junit {
            rig_reports::junit::write(&[&dir], file)?;
            println!("{}", file.display());
        }
        Ok(())
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("report: error: {e}");
            ExitCode::from(2)
        }
    }
}
