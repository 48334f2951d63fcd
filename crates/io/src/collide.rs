//! No command writes over a file it reads: every input is compared with every output
//! (and the output's provenance sidecar) before any work, by canonical path and by
//! (device, inode) — which also catches hard links and symbolic links.
use crate::identity::{identity, same, Identity};
use crate::{IoError, Provenance};
use std::path::Path;

/// Errors with [`IoError::Collision`] when an output file (or its `.meta.json`
/// sidecar) is one of the inputs — the same path, a symbolic link to it or a hard
/// link of it — and with [`IoError::OutputRefused`] when an output is a file the tool
/// may not replace ([`crate::outputs::check_output_file`]: a folder, a file it did
/// not write or one changed since). Arguments are `(argument name, path)`, e.g.
/// `("--input", &args.input)`. Call before any work.
pub fn check_distinct(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<(), IoError> {
    let ins: Vec<Identity> = inputs.iter().map(|(_, p)| identity(p)).collect();
    for (oarg, op) in outputs {
        let side = Provenance::sidecar_path(op);
        for target in [op.to_path_buf(), side] {
            let o = identity(&target);
            for ((iarg, ip), i) in inputs.iter().zip(&ins) {
                if same(i, &o) {
                    return Err(IoError::Collision {
                        input_arg: iarg.to_string(),
                        input: ip.to_path_buf(),
                        output_arg: oarg.to_string(),
                        output: target.clone(),
                    });
                }
            }
        }
    }
    for (oarg, op) in outputs {
        crate::outputs::check_output_file(oarg, op)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_path_links_and_sidecars_collide_distinct_files_do_not() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a.csv");
        std::fs::write(&a, "x\n1\n").unwrap();
        let b = d.path().join("b.csv");
        // distinct, and an output that does not exist yet
        check_distinct(&[("--input", &a)], &[("--output", &b)]).unwrap();
        // the same file by another spelling
        let other = d.path().join("sub/../a.csv");
        std::fs::create_dir(d.path().join("sub")).unwrap();
        let e = check_distinct(&[("--input", &a)], &[("--output", &other)]).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("--input") && s.contains("--output"), "{s}");
        // a hard link
        let h = d.path().join("h.csv");
        std::fs::hard_link(&a, &h).unwrap();
        assert!(check_distinct(&[("--raw", &a)], &[("--output", &h)]).is_err());
        // a symbolic link
        let s = d.path().join("s.csv");
        std::os::unix::fs::symlink(&a, &s).unwrap();
        assert!(check_distinct(&[("--raw", &a)], &[("--output", &s)]).is_err());
        // an input that is the output's sidecar
        let side = Provenance::sidecar_path(&b);
        std::fs::write(&side, "{}").unwrap();
        assert!(check_distinct(&[("--input", &side)], &[("--output", &b)]).is_err());
        // relative against absolute, output in a folder that does not exist yet
        let deep = d.path().join("new/dir/o.csv");
        check_distinct(&[("--input", &a)], &[("--output", &deep)]).unwrap();
    }
}
