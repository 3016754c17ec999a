//! Reads EX files into one region and writes it back: `ex_roundtrip IN… OUT`.
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((out, ins)) = args.split_last() else {
        eprintln!("usage: ex_roundtrip IN… OUT");
        std::process::exit(2);
    };
    let r = match pennate_io::ex::read_files(ins) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    if let Err(e) = pennate_io::ex::write_region(std::path::Path::new(out), &r) {
        eprintln!("{e}");
        std::process::exit(1);
    }
}
