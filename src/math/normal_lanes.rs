//! Standard normal deviates for L independent streams at once ("lanes"): L xoshiro256++
//! generators advanced together as a struct of arrays, and a ziggurat transform whose common
//! case runs lane-wise without branches, so the compiler turns both into vector instructions
//! (2 u64 lanes a register with SSE2, 4 with AVX2). The Monte Carlo of `auvnav paper`
//! ([`crate::analysis::linear_mc`]) draws the deviates of its CHUNK = 8 runs this way.
//!
//! # The streams
//!
//! Stream r of seed s is a xoshiro256++ generator (Blackman & Vigna 2021) whose 256-bit state
//! is the first four 64-bit words of ChaCha8 keyed with s, stream r ([`stream_state`]; the
//! all-zero state, probability 2⁻²⁵⁶, is replaced by a fixed non-zero one). Per step, with
//! state (s₀, s₁, s₂, s₃):
//!
//!   out = rotl(s₀ + s₃, 23) + s₀,   t = s₁ ≪ 17,
//!   s₂ ⊕= s₀,  s₃ ⊕= s₁,  s₁ ⊕= s₂,  s₀ ⊕= s₃,  s₂ ⊕= t,  s₃ = rotl(s₃, 45),
//!
//! 11 integer operations (the rotations 3 each without AVX-512) per 64-bit word. The state of
//! lane b is `s[j][b]`: the same operation on the L lanes is one loop over contiguous words,
//! which vectorises. Lane b of [`NormalLanes::new`]`(s, r₀)` is stream r₀ + b, and a stream's
//! words depend only on (s, r): how streams are grouped into lanes, how many lanes there are
//! and which thread runs them never changes a stream's numbers. Streams are seeded, not
//! jumped: ChaCha8 makes their starting points independent 256-bit keys, so two of R streams
//! of length n overlap with probability ≈ R² n / 2²⁵⁶ (nil for any study here), and stream r
//! costs one ChaCha block to open whatever r is (a jump would cost r·256 steps).
//!
//! # The normal transform
//!
//! The ziggurat of Marsaglia & Tsang (2000) in the ZIGNOR form of Doornik (2005), with 256
//! layers of area V under f(x) = exp(−x²/2): x₁ = R = 3.6541528853610088, V = R f(R) +
//! ∫_R^∞ f = 0.00492867323399, x_{i+1} = f⁻¹(f(xᵢ) + V/xᵢ), x₀ = V/f(R), x₂₅₆ = 0 (the tables
//! [`ZIG_X`], [`ZIG_F`] = f(xᵢ) are rand_distr 0.4's; a test rebuilds every layer's area
//! from them). From one 64-bit word w:
//!
//!   i = w mod 256,   u = 2 + (w ≫ 12)·2⁻⁵² − 3 ∈ [−1, 1),   x = u·xᵢ,
//!
//! and x is the deviate when |x| < x_{i+1} (the fast path: probability 0.988 a word; for
//! 8 lanes all accept with probability 0.91). Bits 0–7 and 12–63 are disjoint, so i and u are
//! independent. The fast path is lane-wise arithmetic and two table loads per lane; a lane that
//! fails it finishes on its own stream with the scalar remainder of the same algorithm (the
//! wedge test f(x_{i+1}) + (f(xᵢ) − f(x_{i+1}))·U < f(x) with a fresh uniform U; for i = 0 the
//! tail beyond R by Marsaglia's (1964) method: x = −ln U₁/R, y = −ln U₂ until 2y > x², giving
//! ±(R + x); else a fresh full draw), so each lane's deviates are exactly those of the scalar
//! algorithm ([`NormalLanes<1>`](NormalLanes)) on its stream. The exponential and logarithm of
//! the rare paths are the platform's libm (`f64::exp`, `f64::ln`): the same binary gives the
//! same bits on any machine of the same platform.
//!
//! Cost (docs/performance.md, "Normal deviates"): one word of 11 integer operations plus
//! ≈ 6 float/integer operations and two loads a deviate on the fast path; the rare paths
//! (1.2 % of words) cost 20–50 ns each, ≈ 0.3–0.6 ns a deviate on average.
//!
//! References: D. Blackman, S. Vigna, "Scrambled linear pseudorandom number generators", ACM
//! TOMS 47(4), 2021. G. Marsaglia, W. W. Tsang, "The ziggurat method for generating random
//! variables", J. Stat. Softw. 5(8), 2000. J. A. Doornik, "An improved ziggurat method to
//! generate normal random samples", 2005. G. Marsaglia, "Generating a variable from the tail
//! of the normal distribution", Technometrics 6(1), 1964.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// R: where the ziggurat's base strip meets its tail, x₁.
pub const ZIG_R: f64 = 3.654152885361008796;

/// The state of stream `stream` of seed `seed`: the first four words of ChaCha8 keyed with
/// `seed` (`seed_from_u64`), stream `stream` (module docs).
pub fn stream_state(seed: u64, stream: u64) -> [u64; 4] {
    let mut c = ChaCha8Rng::seed_from_u64(seed);
    c.set_stream(stream);
    let s = [c.next_u64(), c.next_u64(), c.next_u64(), c.next_u64()];
    // xoshiro's one forbidden state.
    if s == [0; 4] {
        [0x9E37_79B9_7F4A_7C15, 0, 0, 0]
    } else {
        s
    }
}

/// L xoshiro256++ streams advanced together, with their normal transform (module docs).
#[derive(Debug, Clone)]
pub struct NormalLanes<const L: usize> {
    /// `s[j][b]`: word j of lane b's state.
    s: [[u64; L]; 4],
}

/// The ziggurat's fast path on word `w`: (i, x, accepted).
#[inline(always)]
fn fast(w: u64) -> (usize, f64, bool) {
    let i = (w & 0xff) as usize;
    let u = f64::from_bits((w >> 12) | 0x4000_0000_0000_0000) - 3.0;
    let x = u * ZIG_X[i];
    (i, x, x.abs() < ZIG_X[i + 1])
}

/// A uniform number in [0, 1) from the top 53 bits of `w`.
#[inline]
fn unit(w: u64) -> f64 {
    (w >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A uniform number in (0, 1) from the top 52 bits of `w`.
#[inline]
fn open_unit(w: u64) -> f64 {
    ((w >> 12) as f64 + 0.5) * (1.0 / (1u64 << 52) as f64)
}

impl<const L: usize> NormalLanes<L> {
    /// Lane b is stream `first + b` of `seed`.
    pub fn new(seed: u64, first: u64) -> Self {
        let mut states = [[0u64; 4]; L];
        for (b, st) in states.iter_mut().enumerate() {
            *st = stream_state(seed, first + b as u64);
        }
        Self::from_states(&states)
    }

    /// Lanes with the given xoshiro256++ states (`states[b]` = (s₀, s₁, s₂, s₃) of lane b, not
    /// all zero). Panics unless 1 ≤ L ≤ 64 (a lane mask is one u64).
    pub fn from_states(states: &[[u64; 4]; L]) -> Self {
        assert!((1..=64).contains(&L), "NormalLanes: 1 to 64 lanes, not {L}");
        let mut s = [[0u64; L]; 4];
        for (b, st) in states.iter().enumerate() {
            for j in 0..4 {
                s[j][b] = st[j];
            }
        }
        NormalLanes { s }
    }

    /// The next 64-bit word of every lane: 4 lanes an operation ([`wide::u64x4`]: one AVX2
    /// register, or two SSE2 ones) when L is a multiple of 4, one lane at a time otherwise.
    #[inline(always)]
    pub fn next_u64(&mut self) -> [u64; L] {
        if L % 4 == 0 {
            return self.next_u64_x4();
        }
        let [s0, s1, s2, s3] = &mut self.s;
        let mut out = [0u64; L];
        for b in 0..L {
            out[b] = s0[b].wrapping_add(s3[b]).rotate_left(23).wrapping_add(s0[b]);
            let t = s1[b] << 17;
            s2[b] ^= s0[b];
            s3[b] ^= s1[b];
            s1[b] ^= s2[b];
            s0[b] ^= s3[b];
            s2[b] ^= t;
            s3[b] = s3[b].rotate_left(45);
        }
        out
    }

    /// [`Self::next_u64`] for L a multiple of 4, in [`wide::u64x4`] vectors (the compiler does
    /// not vectorise the scalar loop: without AVX-512 a 64-bit rotation is two shifts and an or).
    #[inline(always)]
    fn next_u64_x4(&mut self) -> [u64; L] {
        use wide::u64x4;
        #[inline(always)]
        fn rotl(x: u64x4, k: u32) -> u64x4 {
            (x << k) | (x >> (64 - k))
        }
        let mut out = [0u64; L];
        let ld = |a: &[u64; L], c: usize| u64x4::new([a[4 * c], a[4 * c + 1], a[4 * c + 2], a[4 * c + 3]]);
        for c in 0..L / 4 {
            let (mut s0, mut s1, mut s2, mut s3) = (ld(&self.s[0], c), ld(&self.s[1], c), ld(&self.s[2], c), ld(&self.s[3], c));
            let o = rotl(s0 + s3, 23) + s0;
            let t = s1 << 17u32;
            s2 ^= s0;
            s3 ^= s1;
            s1 ^= s2;
            s0 ^= s3;
            s2 ^= t;
            s3 = rotl(s3, 45);
            for (j, v) in [s0, s1, s2, s3].into_iter().enumerate() {
                self.s[j][4 * c..4 * c + 4].copy_from_slice(&v.to_array());
            }
            out[4 * c..4 * c + 4].copy_from_slice(&o.to_array());
        }
        out
    }

    /// The next word of lane `b` alone.
    #[inline]
    fn lane_u64(&mut self, b: usize) -> u64 {
        let [s0, s1, s2, s3] = &mut self.s;
        let out = s0[b].wrapping_add(s3[b]).rotate_left(23).wrapping_add(s0[b]);
        let t = s1[b] << 17;
        s2[b] ^= s0[b];
        s3[b] ^= s1[b];
        s1[b] ^= s2[b];
        s0[b] ^= s3[b];
        s2[b] ^= t;
        s3[b] = s3[b].rotate_left(45);
        out
    }

    /// The next standard normal deviate of every lane: the fast path on all lanes at once,
    /// then the scalar remainder on each lane that failed it (module docs).
    #[inline(always)]
    pub fn next_normal(&mut self) -> [f64; L] {
        let w = self.next_u64();
        let mut out = [0.0f64; L];
        let mut failed = 0u64;
        for b in 0..L {
            let (_, x, ok) = fast(w[b]);
            out[b] = x;
            failed |= u64::from(!ok) << b;
        }
        while failed != 0 {
            let b = failed.trailing_zeros() as usize;
            out[b] = self.slow(w[b], b);
            failed &= failed - 1;
        }
        out
    }

    /// The ziggurat after word `w` of lane `b` failed the fast path: wedge or tail, else draw
    /// again on lane b's stream until a deviate is accepted.
    #[cold]
    #[inline(never)]
    fn slow(&mut self, mut w: u64, b: usize) -> f64 {
        loop {
            let (i, x, ok) = fast(w);
            if ok {
                return x;
            }
            if i == 0 {
                return self.tail(b, x < 0.0);
            }
            let f = |x: f64| (-0.5 * x * x).exp();
            if ZIG_F[i + 1] + (ZIG_F[i] - ZIG_F[i + 1]) * unit(self.lane_u64(b)) < f(x) {
                return x;
            }
            w = self.lane_u64(b);
        }
    }

    /// A deviate beyond ±R on lane `b` (Marsaglia 1964).
    fn tail(&mut self, b: usize, negative: bool) -> f64 {
        loop {
            let x = -open_unit(self.lane_u64(b)).ln() / ZIG_R;
            let y = -open_unit(self.lane_u64(b)).ln();
            if 2.0 * y > x * x {
                return if negative { -(ZIG_R + x) } else { ZIG_R + x };
            }
        }
    }
}

/// A source of standard normal deviates taken one at a time: what a sensor simulator draws its
/// noise from ([`crate::sim::imu::ImuSim::measure`]). Every [`rand::RngCore`] is one (rand_distr's
/// ziggurat, `StandardNormal`, one deviate a call); [`BufferedNormals`] is the lane-wise
/// generator behind a buffer.
pub trait NormalSource {
    /// The next standard normal deviate.
    fn normal(&mut self) -> f64;
}

impl<R: RngCore> NormalSource for R {
    #[inline]
    fn normal(&mut self) -> f64 {
        rand_distr::Distribution::sample(&rand_distr::StandardNormal, self)
    }
}

/// One sequence of standard normal deviates drawn L at a time by [`NormalLanes<L>`]: the
/// deviates of lanes 0, 1, …, L − 1 of the first step, then of the second step, and so on.
/// The lanes are L independent xoshiro256++ streams, so the sequence is L interleaved
/// independent ones; it is the same for a given set of states whatever else the program does.
/// Cost: one lane-wise step (≈ 2 ns a deviate, bench row "normal deviates") and a buffer read,
/// against ≈ 11 ns a deviate for rand_distr's ziggurat over ChaCha8.
#[derive(Debug, Clone)]
pub struct BufferedNormals<const L: usize> {
    lanes: NormalLanes<L>,
    buf: [f64; L],
    next: usize,
}

impl<const L: usize> BufferedNormals<L> {
    /// Lanes whose xoshiro256++ states are the next 4·L words of `rng` (lane b's four words
    /// after lane b − 1's; an all-zero state, probability 2⁻²⁵⁶, replaced as in
    /// [`stream_state`]). A simulator keyed by (seed, run) seeds these from that run's stream,
    /// so the deviates depend only on the seed and the run.
    pub fn from_rng<R: RngCore>(rng: &mut R) -> Self {
        let mut states = [[0u64; 4]; L];
        for st in states.iter_mut() {
            *st = [rng.next_u64(), rng.next_u64(), rng.next_u64(), rng.next_u64()];
            if *st == [0; 4] {
                *st = [0x9E37_79B9_7F4A_7C15, 0, 0, 0];
            }
        }
        BufferedNormals { lanes: NormalLanes::from_states(&states), buf: [0.0; L], next: L }
    }
}

impl<const L: usize> NormalSource for BufferedNormals<L> {
    #[inline(always)]
    fn normal(&mut self) -> f64 {
        if self.next == L {
            self.buf = self.lanes.next_normal();
            self.next = 0;
        }
        let x = self.buf[self.next];
        self.next += 1;
        x
    }
}

/// The ziggurat's x₀ … x₂₅₆ (module docs), from rand_distr 0.4 (`ziggurat_tables.rs`, MIT or
/// Apache-2.0, the Rand project developers).
#[rustfmt::skip]
pub static ZIG_X: [f64; 257] = [
    3.910757959537090045, 3.654152885361008796, 3.449278298560964462, 3.320244733839166074,
    3.224575052047029100, 3.147889289517149969, 3.083526132001233044, 3.027837791768635434,
    2.978603279880844834, 2.934366867207854224, 2.894121053612348060, 2.857138730872132548,
    2.822877396825325125, 2.790921174000785765, 2.760944005278822555, 2.732685359042827056,
    2.705933656121858100, 2.680514643284522158, 2.656283037575502437, 2.633116393630324570,
    2.610910518487548515, 2.589575986706995181, 2.569035452680536569, 2.549221550323460761,
    2.530075232158516929, 2.511544441625342294, 2.493583041269680667, 2.476149939669143318,
    2.459208374333311298, 2.442725318198956774, 2.426670984935725972, 2.411018413899685520,
    2.395743119780480601, 2.380822795170626005, 2.366237056715818632, 2.351967227377659952,
    2.337996148795031370, 2.324308018869623016, 2.310888250599850036, 2.297723348901329565,
    2.284800802722946056, 2.272108990226823888, 2.259637095172217780, 2.247375032945807760,
    2.235313384928327984, 2.223443340090905718, 2.211756642882544366, 2.200245546609647995,
    2.188902771624720689, 2.177721467738641614, 2.166695180352645966, 2.155817819875063268,
    2.145083634046203613, 2.134487182844320152, 2.124023315687815661, 2.113687150684933957,
    2.103474055713146829, 2.093379631137050279, 2.083399693996551783, 2.073530263516978778,
    2.063767547809956415, 2.054107931648864849, 2.044547965215732788, 2.035084353727808715,
    2.025713947862032960, 2.016433734904371722, 2.007240830558684852, 1.998132471356564244,
    1.989106007615571325, 1.980158896898598364, 1.971288697931769640, 1.962493064942461896,
    1.953769742382734043, 1.945116560006753925, 1.936531428273758904, 1.928012334050718257,
    1.919557336591228847, 1.911164563769282232, 1.902832208548446369, 1.894558525668710081,
    1.886341828534776388, 1.878180486290977669, 1.870072921069236838, 1.862017605397632281,
    1.854013059758148119, 1.846057850283119750, 1.838150586580728607, 1.830289919680666566,
    1.822474540091783224, 1.814703175964167636, 1.806974591348693426, 1.799287584547580199,
    1.791640986550010028, 1.784033659547276329, 1.776464495522344977, 1.768932414909077933,
    1.761436365316706665, 1.753975320315455111, 1.746548278279492994, 1.739154261283669012,
    1.731792314050707216, 1.724461502945775715, 1.717160915015540690, 1.709889657069006086,
    1.702646854797613907, 1.695431651932238548, 1.688243209434858727, 1.681080704722823338,
    1.673943330923760353, 1.666830296159286684, 1.659740822855789499, 1.652674147080648526,
    1.645629517902360339, 1.638606196773111146, 1.631603456932422036, 1.624620582830568427,
    1.617656869570534228, 1.610711622367333673, 1.603784156023583041, 1.596873794420261339,
    1.589979870021648534, 1.583101723393471438, 1.576238702733332886, 1.569390163412534456,
    1.562555467528439657, 1.555733983466554893, 1.548925085471535512, 1.542128153226347553,
    1.535342571438843118, 1.528567729435024614, 1.521803020758293101, 1.515047842773992404,
    1.508301596278571965, 1.501563685112706548, 1.494833515777718391, 1.488110497054654369,
    1.481394039625375747, 1.474683555695025516, 1.467978458615230908, 1.461278162507407830,
    1.454582081885523293, 1.447889631277669675, 1.441200224845798017, 1.434513276002946425,
    1.427828197027290358, 1.421144398672323117, 1.414461289772464658, 1.407778276843371534,
    1.401094763676202559, 1.394410150925071257, 1.387723835686884621, 1.381035211072741964,
    1.374343665770030531, 1.367648583594317957, 1.360949343030101844, 1.354245316759430606,
    1.347535871177359290, 1.340820365893152122, 1.334098153216083604, 1.327368577624624679,
    1.320630975217730096, 1.313884673146868964, 1.307128989027353860, 1.300363230327433728,
    1.293586693733517645, 1.286798664489786415, 1.279998415710333237, 1.273185207661843732,
    1.266358287014688333, 1.259516886060144225, 1.252660221891297887, 1.245787495544997903,
    1.238897891102027415, 1.231990574742445110, 1.225064693752808020, 1.218119375481726552,
    1.211153726239911244, 1.204166830140560140, 1.197157747875585931, 1.190125515422801650,
    1.183069142678760732, 1.175987612011489825, 1.168879876726833800, 1.161744859441574240,
    1.154581450355851802, 1.147388505416733873, 1.140164844363995789, 1.132909248648336975,
    1.125620459211294389, 1.118297174115062909, 1.110938046009249502, 1.103541679420268151,
    1.096106627847603487, 1.088631390649514197, 1.081114409698889389, 1.073554065787871714,
    1.065948674757506653, 1.058296483326006454, 1.050595664586207123, 1.042844313139370538,
    1.035040439828605274, 1.027181966030751292, 1.019266717460529215, 1.011292417434978441,
    1.003256679539591412, 0.995156999629943084, 0.986990747093846266, 0.978755155288937750,
    0.970447311058864615, 0.962064143217605250, 0.953602409875572654, 0.945058684462571130,
    0.936429340280896860, 0.927710533396234771, 0.918898183643734989, 0.909987953490768997,
    0.900975224455174528, 0.891855070726792376, 0.882622229578910122, 0.873271068082494550,
    0.863795545546826915, 0.854189171001560554, 0.844444954902423661, 0.834555354079518752,
    0.824512208745288633, 0.814306670128064347, 0.803929116982664893, 0.793369058833152785,
    0.782615023299588763, 0.771654424216739354, 0.760473406422083165, 0.749056662009581653,
    0.737387211425838629, 0.725446140901303549, 0.713212285182022732, 0.700661841097584448,
    0.687767892786257717, 0.674499822827436479, 0.660822574234205984, 0.646695714884388928,
    0.632072236375024632, 0.616896989996235545, 0.601104617743940417, 0.584616766093722262,
    0.567338257040473026, 0.549151702313026790, 0.529909720646495108, 0.509423329585933393,
    0.487443966121754335, 0.463634336771763245, 0.437518402186662658, 0.408389134588000746,
    0.375121332850465727, 0.335737519180459465, 0.286174591747260509, 0.215241895913273806,
    0.000000000000000000,];

/// f(xᵢ) = exp(−xᵢ²/2) of [`ZIG_X`] (same source).
#[rustfmt::skip]
pub static ZIG_F: [f64; 257] = [
    0.000477467764586655, 0.001260285930498598, 0.002609072746106363, 0.004037972593371872,
    0.005522403299264754, 0.007050875471392110, 0.008616582769422917, 0.010214971439731100,
    0.011842757857943104, 0.013497450601780807, 0.015177088307982072, 0.016880083152595839,
    0.018605121275783350, 0.020351096230109354, 0.022117062707379922, 0.023902203305873237,
    0.025705804008632656, 0.027527235669693315, 0.029365939758230111, 0.031221417192023690,
    0.033093219458688698, 0.034980941461833073, 0.036884215688691151, 0.038802707404656918,
    0.040736110656078753, 0.042684144916619378, 0.044646552251446536, 0.046623094902089664,
    0.048613553216035145, 0.050617723861121788, 0.052635418276973649, 0.054666461325077916,
    0.056710690106399467, 0.058767952921137984, 0.060838108349751806, 0.062921024437977854,
    0.065016577971470438, 0.067124653828023989, 0.069245144397250269, 0.071377949059141965,
    0.073522973714240991, 0.075680130359194964, 0.077849336702372207, 0.080030515814947509,
    0.082223595813495684, 0.084428509570654661, 0.086645194450867782, 0.088873592068594229,
    0.091113648066700734, 0.093365311913026619, 0.095628536713353335, 0.097903279039215627,
    0.100189498769172020, 0.102487158942306270, 0.104796225622867056, 0.107116667775072880,
    0.109448457147210021, 0.111791568164245583, 0.114145977828255210, 0.116511665626037014,
    0.118888613443345698, 0.121276805485235437, 0.123676228202051403, 0.126086870220650349,
    0.128508722280473636, 0.130941777174128166, 0.133386029692162844, 0.135841476571757352,
    0.138308116449064322, 0.140785949814968309, 0.143274978974047118, 0.145775208006537926,
    0.148286642733128721, 0.150809290682410169, 0.153343161060837674, 0.155888264725064563,
    0.158444614156520225, 0.161012223438117663, 0.163591108232982951, 0.166181285765110071,
    0.168782774801850333, 0.171395595638155623, 0.174019770082499359, 0.176655321444406654,
    0.179302274523530397, 0.181960655600216487, 0.184630492427504539, 0.187311814224516926,
    0.190004651671193070, 0.192709036904328807, 0.195425003514885592, 0.198152586546538112,
    0.200891822495431333, 0.203642749311121501, 0.206405406398679298, 0.209179834621935651,
    0.211966076307852941, 0.214764175252008499, 0.217574176725178370, 0.220396127481011589,
    0.223230075764789593, 0.226076071323264877, 0.228934165415577484, 0.231804410825248525,
    0.234686861873252689, 0.237581574432173676, 0.240488605941449107, 0.243408015423711988,
    0.246339863502238771, 0.249284212419516704, 0.252241126056943765, 0.255210669955677150,
    0.258192911338648023, 0.261187919133763713, 0.264195763998317568, 0.267216518344631837,
    0.270250256366959984, 0.273297054069675804, 0.276356989296781264, 0.279430141762765316,
    0.282516593084849388, 0.285616426816658109, 0.288729728483353931, 0.291856585618280984,
    0.294997087801162572, 0.298151326697901342, 0.301319396102034120, 0.304501391977896274,
    0.307697412505553769, 0.310907558127563710, 0.314131931597630143, 0.317370638031222396,
    0.320623784958230129, 0.323891482377732021, 0.327173842814958593, 0.330470981380537099,
    0.333783015832108509, 0.337110066638412809, 0.340452257045945450, 0.343809713148291340,
    0.347182563958251478, 0.350570941482881204, 0.353974980801569250, 0.357394820147290515,
    0.360830600991175754, 0.364282468130549597, 0.367750569780596226, 0.371235057669821344,
    0.374736087139491414, 0.378253817247238111, 0.381788410875031348, 0.385340034841733958,
    0.388908860020464597, 0.392495061461010764, 0.396098818517547080, 0.399720314981931668,
    0.403359739222868885, 0.407017284331247953, 0.410693148271983222, 0.414387534042706784,
    0.418100649839684591, 0.421832709231353298, 0.425583931339900579, 0.429354541031341519,
    0.433144769114574058, 0.436954852549929273, 0.440785034667769915, 0.444635565397727750,
    0.448506701509214067, 0.452398706863882505, 0.456311852680773566, 0.460246417814923481,
    0.464202689050278838, 0.468180961407822172, 0.472181538469883255, 0.476204732721683788,
    0.480250865911249714, 0.484320269428911598, 0.488413284707712059, 0.492530263646148658,
    0.496671569054796314, 0.500837575128482149, 0.505028667945828791, 0.509245245998136142,
    0.513487720749743026, 0.517756517232200619, 0.522052074674794864, 0.526374847174186700,
    0.530725304406193921, 0.535103932383019565, 0.539511234259544614, 0.543947731192649941,
    0.548413963257921133, 0.552910490428519918, 0.557437893621486324, 0.561996775817277916,
    0.566587763258951771, 0.571211506738074970, 0.575868682975210544, 0.580559996103683473,
    0.585286179266300333, 0.590047996335791969, 0.594846243770991268, 0.599681752622167719,
    0.604555390700549533, 0.609468064928895381, 0.614420723892076803, 0.619414360609039205,
    0.624450015550274240, 0.629528779928128279, 0.634651799290960050, 0.639820277456438991,
    0.645035480824251883, 0.650298743114294586, 0.655611470583224665, 0.660975147780241357,
    0.666391343912380640, 0.671861719900766374, 0.677388036222513090, 0.682972161648791376,
    0.688616083008527058, 0.694321916130032579, 0.700091918140490099, 0.705928501336797409,
    0.711834248882358467, 0.717811932634901395, 0.723864533472881599, 0.729995264565802437,
    0.736207598131266683, 0.742505296344636245, 0.748892447223726720, 0.755373506511754500,
    0.761953346841546475, 0.768637315803334831, 0.775431304986138326, 0.782341832659861902,
    0.789376143571198563, 0.796542330428254619, 0.803849483176389490, 0.811307874318219935,
    0.818929191609414797, 0.826726833952094231, 0.834716292992930375, 0.842915653118441077,
    0.851346258465123684, 0.860033621203008636, 0.869008688043793165, 0.878309655816146839,
    0.887984660763399880, 0.898095921906304051, 0.908726440060562912, 0.919991505048360247,
    0.932060075968990209, 0.945198953453078028, 0.959879091812415930, 0.977101701282731328,
    1.000000000000000000,];
