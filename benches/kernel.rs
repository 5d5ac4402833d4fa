//! Criterion benches of the core kernels: the J grid minimum (pairs of
//! controller × frequency), the peak refinement, and the closed-loop roots.
use _native::count::{Counter, Walk};
use _native::criterion::{grid_minimum, FrequencyData, Pairs, Row, RowCoeffs, TILE};
use _native::peak::refine_peak;
use _native::roots::{RootFinder, Workspace};
use _native::{charpoly::CharPoly, DelayModel, Plant};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use std::hint::black_box;

fn cstr() -> Plant {
    Plant::new(&[1.308], &[84.347115, 19.756, 1.0], 4.896).unwrap()
}

fn frequencies(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| 1e-3 * 3000f64.powf(k as f64 / (n - 1) as f64))
        .collect()
}

fn kernel(c: &mut Criterion) {
    let p = cstr();
    let fd = FrequencyData::new(&p, &frequencies(1000));
    let kp: Vec<f64> = (0..TILE).map(|i| 0.01 * i as f64).collect();
    let ki = vec![0.03; TILE];
    let mut g = c.benchmark_group("j_kernel");
    g.throughput(Throughput::Elements((TILE * 1000) as u64));
    let (mut m, mut at) = (vec![0.0; TILE], vec![0u64; TILE]);
    g.bench_function("pairs_256x1000", |b| {
        b.iter(|| {
            grid_minimum(
                &fd,
                &Pairs {
                    kp: black_box(&kp),
                    ki: &ki,
                },
                &mut m,
                &mut at,
                None,
            )
        })
    });
    let coeffs = RowCoeffs::new(&fd, 0.03);
    g.bench_function("row_256x1000", |b| {
        b.iter(|| {
            grid_minimum(
                &fd,
                &Row {
                    kp: black_box(&kp),
                    coeffs: &coeffs,
                },
                &mut m,
                &mut at,
                None,
            )
        })
    });
    g.finish();
    let row = Row {
        kp: &kp,
        coeffs: &coeffs,
    };
    grid_minimum(&fd, &row, &mut m, &mut at, None);
    c.bench_function("refine_peak", |b| {
        b.iter(|| {
            refine_peak(
                &p,
                &fd,
                black_box(0.8),
                0.03,
                at[80] as usize,
                m[80],
                f64::INFINITY,
            )
        })
    });
}

fn roots(c: &mut Criterion) {
    for (name, plant) in [
        ("abscissa_exact_delay", cstr()),
        (
            "abscissa_pade_cascade2",
            cstr().approximate(DelayModel::PadeCascade(2)).unwrap(),
        ),
    ] {
        let f = RootFinder::new(&plant);
        c.bench_function(name, |b| {
            b.iter_batched_ref(
                Workspace::default,
                |ws| f.abscissa(black_box(0.8), 0.03, ws, false),
                BatchSize::SmallInput,
            )
        });
        // Along a grid row, each point warm-starts from the previous one.
        let mut g = c.benchmark_group(format!("{name}_row"));
        g.throughput(Throughput::Elements(1000));
        g.bench_function("1000_points", |b| {
            let mut ws = Workspace::default();
            b.iter(|| {
                (0..1000)
                    .map(|i| f.abscissa(0.1 + 2e-3 * i as f64, black_box(0.03), &mut ws, true))
                    .fold(f64::NEG_INFINITY, f64::max)
            })
        });
        g.finish();
    }
    // The argument-principle count alone, on the stability line.
    let plant = cstr();
    let counter = Counter::new(&CharPoly::new(&plant), plant.frequency_scale());
    c.bench_function("count_exact_delay", |b| {
        b.iter_batched_ref(
            Walk::default,
            |walk| counter.count(black_box(0.8), 0.03, 0.0, walk),
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, kernel, roots);
criterion_main!(benches);
