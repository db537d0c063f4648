//! Stable-toolchain fuzzing of the PD0 reader (proptest): arbitrary bytes, and real ensembles
//! with random edits, splices and cuts. The reader must not panic and must account for every
//! byte. `PROPTEST_CASES=100000 cargo test --release --test pd0_fuzz` runs it longer.

use auvnav::formats::pd0;
use proptest::prelude::*;
use std::sync::OnceLock;

fn seed_file() -> &'static [u8] {
    static B: OnceLock<Vec<u8>> = OnceLock::new();
    B.get_or_init(|| {
        let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pd0/RiverPro_test01.PD0");
        std::fs::read(p).unwrap()[..20_000].to_vec()
    })
}

fn check(b: &[u8]) {
    let p = pd0::decode(b);
    let inside: usize = p.ensembles.iter().map(|e| e.size).sum();
    assert_eq!(inside + p.stats.bytes_skipped, b.len());
    assert_eq!(p.stats.rejections.len(), p.stats.rejected.values().sum::<usize>());
    for e in &p.ensembles {
        assert!(e.variable.time.is_valid());
        assert!(e.variable.heading_deg.is_finite());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes(b in proptest::collection::vec(any::<u8>(), 0..4096)) {
        check(&b);
    }

    #[test]
    fn headers_in_noise(b in proptest::collection::vec(prop_oneof![Just(0x7Fu8), any::<u8>()], 0..2048)) {
        check(&b);
    }

    #[test]
    fn mutated_real_ensembles(edits in proptest::collection::vec((0usize..20_000, any::<u8>()), 0..20), cut in 0usize..20_000) {
        let mut b = seed_file().to_vec();
        for (i, v) in edits {
            b[i] = v;
        }
        b.truncate(cut.max(1));
        check(&b);
    }

    #[test]
    fn spliced_real_ensembles(a in 0usize..20_000, n in 0usize..5000, at in 0usize..20_000) {
        let s = seed_file();
        let mut b = s[..at].to_vec();
        b.extend_from_slice(&s[a..(a + n).min(s.len())]);
        b.extend_from_slice(&s[at..]);
        check(&b);
    }
}
