//! Every input the fuzzer (fuzz/main.rs) found, replayed: each is refused with an error, never a
//! panic or an allocation sized by a corrupt field. The seeds each target starts from parse.

#[path = "../fuzz/targets.rs"]
mod targets;

use targets::{run, scratch, seed, TARGETS};

#[global_allocator]
static ALLOC: targets::Guarded = targets::Guarded;

#[test]
fn every_fuzz_target_reads_its_seeds() {
    for t in TARGETS {
        let dir = scratch(&format!("seeds-{}", t.name));
        let s = seed(t).unwrap();
        if let Err(e) = run(t, &dir, &s) {
            panic!("{}: its seed is refused: {e}", t.name);
        }
        // A mender computes the checksum as the format does: a valid file stays as it is.
        if let Some(mend) = t.mend {
            let mut m = s.clone();
            mend(&mut m);
            assert!(m == s, "{}: mending a valid seed changed it", t.name);
        }
        let _ = std::fs::remove_dir_all(dir);
    }
}

#[test]
fn every_fuzz_finding_is_an_error() {
    let mut n = 0;
    for t in TARGETS {
        let folder = targets::root().join("fuzz/regressions").join(t.name);
        let Ok(entries) = std::fs::read_dir(&folder) else {
            continue;
        };
        let dir = scratch(&format!("regressions-{}", t.name));
        for e in entries {
            let path = e.unwrap().path();
            let bytes = std::fs::read(&path).unwrap();
            let out = std::panic::catch_unwind(|| run(t, &dir, &bytes));
            match out {
                Ok(Err(msg)) => assert!(!msg.is_empty(), "{}", path.display()),
                Ok(Ok(())) => panic!("{}: accepted", path.display()),
                Err(_) => panic!("{}: panicked", path.display()),
            }
            n += 1;
        }
        let _ = std::fs::remove_dir_all(dir);
    }
    assert!(n >= 3, "{n} regression inputs");
}
