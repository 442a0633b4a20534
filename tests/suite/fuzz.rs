//! Bounded fuzzing: random bytes and mutated valid files of every format go to
//! `read_bytes`, which must return (Ok or Err) and never panic.

use std::panic::{AssertUnwindSafe, catch_unwind};

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use tilekit::mesh::io::{self, FileFormat};

use crate::files::*;

/// Cases per format; `TILEKIT_FUZZ_CASES` runs more for a longer local search.
fn cases() -> usize {
    std::env::var("TILEKIT_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000)
}

/// Apply 1–6 random edits: bit flips, truncation, insertion, deletion, overwrite.
fn mutate(rng: &mut StdRng, seed: &[u8]) -> Vec<u8> {
    let mut data = seed.to_vec();
    for _ in 0..rng.random_range(1..=6) {
        let len = data.len();
        match rng.random_range(0..5) {
            0 if len > 0 => {
                let i = rng.random_range(0..len);
                data[i] ^= 1 << rng.random_range(0..8);
            }
            1 => data.truncate(rng.random_range(0..=len)),
            2 => {
                let at = rng.random_range(0..=len);
                let n = rng.random_range(1..16);
                let insert: Vec<u8> = (0..n).map(|_| rng.random::<u8>()).collect();
                data.splice(at..at, insert);
            }
            3 if len > 0 => {
                let at = rng.random_range(0..len);
                let end = (at + rng.random_range(1..64)).min(len);
                data.drain(at..end);
            }
            4 if len > 0 => {
                let i = rng.random_range(0..len);
                data[i] = rng.random::<u8>();
            }
            _ => {}
        }
    }
    data
}

fn random_bytes(rng: &mut StdRng) -> Vec<u8> {
    let n = rng.random_range(0..1500);
    (0..n).map(|_| rng.random::<u8>()).collect()
}

/// Run every case; report each input that panicked.
fn fuzz(format: FileFormat, seed: u64, mut case: impl FnMut(&mut StdRng) -> Vec<u8>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut panicked = Vec::new();
    let (mut ok, mut err, mut backstop) = (0, 0, 0);
    let cases = cases();
    for i in 0..cases {
        let input = case(&mut rng);
        match catch_unwind(AssertUnwindSafe(|| io::read_bytes(&input, format))) {
            Ok(Ok(_)) => ok += 1,
            Ok(Err(e)) => {
                err += 1;
                let message = e.to_string();
                assert!(!message.is_empty());
                // Readers turn a third-party panic into this error; count how often.
                backstop += usize::from(message.contains("failed on this input"));
            }
            Err(_) => panicked.push((i, input)),
        }
    }
    println!(
        "{format:?}: {ok} ok, {err} errors ({backstop} from a caught parser panic), {} panics",
        panicked.len()
    );
    if let Some((i, input)) = panicked.first() {
        let shown: Vec<u8> = input.iter().copied().take(300).collect();
        panic!(
            "{format:?}: {} of {cases} inputs panicked; first is case {i}: {:?}",
            panicked.len(),
            String::from_utf8_lossy(&shown)
        );
    }
}

fn seeds_mesh() -> tilekit::mesh::Mesh {
    let mut mesh = cube();
    mesh.append(&cube().translated(glam::DVec3::new(2.0, 0.5, -1.0)));
    mesh
}

#[test]
fn fuzz_stl() {
    let binary = binary_stl(&seeds_mesh(), b"solid fuzz");
    let ascii = ascii_stl(&cube(), "solid fuzz").into_bytes();
    fuzz(FileFormat::Stl, 1, |rng| match rng.random_range(0..10) {
        0 => random_bytes(rng),
        1..=5 => mutate(rng, &binary),
        _ => mutate(rng, &ascii),
    });
}

#[test]
fn fuzz_obj() {
    let written = io::write_bytes(&seeds_mesh(), FileFormat::Obj).unwrap();
    let polygons = b"o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
                     f 1/1/1 2/1/1 3/1/1 4/1/1\ng b\nf -1 -2 -3\nl 1 2\nusemtl x\nmtllib m.mtl\n"
        .to_vec();
    fuzz(FileFormat::Obj, 2, |rng| match rng.random_range(0..10) {
        0 => random_bytes(rng),
        1..=5 => mutate(rng, &written),
        _ => mutate(rng, &polygons),
    });
}

#[test]
fn fuzz_3mf() {
    let written = io::write_bytes(&seeds_mesh(), FileFormat::ThreeMf).unwrap();
    let model = model_xml(
        "millimeter",
        &(object_xml(1, &cube())
            + "<object id=\"2\"><components><component objectid=\"1\" \
               transform=\"1 0 0 0 1 0 0 0 1 3 0 0\"/><component objectid=\"1\"/>\
               </components></object>\n"),
        "<item objectid=\"2\" transform=\"0 1 0 -1 0 0 0 0 1 5 6 7\"/>\n<item objectid=\"1\"/>\n",
    )
    .into_bytes();
    fuzz(FileFormat::ThreeMf, 3, |rng| {
        match rng.random_range(0..10) {
            0 => random_bytes(rng),
            1..=3 => mutate(rng, &written),
            // Mutate the XML inside an intact zip so the XML parser is exercised too.
            4..=7 => threemf(&String::from_utf8_lossy(&mutate(rng, &model))),
            _ => zip(&[
                ("_rels/.rels", &mutate(rng, RELS.as_bytes())),
                ("3D/3dmodel.model", &model),
            ]),
        }
    });
}
