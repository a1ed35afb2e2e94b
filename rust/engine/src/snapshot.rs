//! Snapshots: a world's (or a batch's) whole episode state as a versioned, checked byte blob, so
//! an episode can be saved mid-way and continued bit for bit (same observations, rewards,
//! infos, metrics and RNG stream as the uninterrupted run).
//!
//! ## Format (all integers little-endian)
//!
//! | bytes | what |
//! |---|---|
//! | 8 | magic `SWCSNAP\0` |
//! | 4 | format version ([`FORMAT_VERSION`]) |
//! | 1 | kind: 1 world, 2 batch (all environments), 3 one environment of a batch |
//! | 8 | config fingerprint: FNV-1a 64 of the config's canonical JSON ([`config_fingerprint`]) |
//! | 8 | payload length |
//! | … | payload |
//! | 8 | checksum: FNV-1a 64 of every byte before it |
//!
//! A world's payload holds the phase, `max_cycles`, the RNG (key, stream, word position), and
//! during an episode: the RNG as it was when the episode began, the step count, the drones'
//! state, the raster's episode state (each cell array raw, run-length or delta coded, whichever is
//! smallest), the metrics' running sums and
//! the last step's info; then an opaque *shell* section for the caller (the Python env keeps
//! its own state there).
//!
//! **What is rebuilt, not stored.** The bandwidth field, the episode's map (procedural zones
//! included) and the rules' per-episode state are functions of the config and of the RNG at the
//! episode's start, so [`World::restore`] replays the reset from that RNG state and then
//! overwrites the dynamic state. Rules must therefore keep no episode state besides what
//! `on_reset` builds (true of every rule today; a rule that accumulates state in `on_step`
//! must add it here). The swarm geometry is recomputed from the stored footprints.
//!
//! **Checked before use.** The magic, version, kind, length, checksum and fingerprint are
//! checked first; then every section is decoded into owned values whose sizes are the world's
//! own (never a size read from the blob: a length field that disagrees is an error before any
//! allocation) and whose indices are range-checked; only then is the world changed. A bad blob
//! is an [`Error::Argument`] naming what is wrong, and the world is left as it was.

use crate::batch::{BatchWorld, Slot};
use crate::config::ScenarioConfig;
use crate::coverage::RasterState;
use crate::error::{Error, Result};
use crate::geometry::Rect;
use crate::metrics::{Metrics, MetricsReport};
use crate::rng::SimRng;
use crate::world::{Phase, StepInfo, World};

/// The first eight bytes of every snapshot.
pub const MAGIC: &[u8; 8] = b"SWCSNAP\0";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 3;
const HEADER: usize = 8 + 4 + 1 + 8 + 8;
const TRAILER: usize = 8;

/// What a blob holds (byte 12 of the header).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    World = 1,
    Batch = 2,
    BatchEnv = 3,
}

impl Kind {
    fn name(k: u8) -> &'static str {
        match k {
            1 => "a world",
            2 => "a whole batch",
            3 => "one batch environment",
            _ => "an unknown kind",
        }
    }
}

/// FNV-1a, 64 bits: a cheap checksum against truncation and corruption (not a MAC).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The fingerprint of a config: FNV-1a 64 of its JSON (field order fixed by the struct, floats
/// printed shortest-exact), so equal configs, and only those, share it across processes.
pub fn config_fingerprint(cfg: &ScenarioConfig) -> u64 {
    fnv1a64(&serde_json::to_vec(cfg).expect("a config serialises"))
}

fn bad(what: &str, message: impl std::fmt::Display) -> Error {
    Error::argument("snapshot", format!("{what}: {message}"))
}

// ----- envelope -----

/// Wraps `payload` in the header and checksum.
fn seal(kind: Kind, fingerprint: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER + payload.len() + TRAILER);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.push(kind as u8);
    out.extend_from_slice(&fingerprint.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let sum = fnv1a64(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// Checks the envelope of `blob` and returns its payload.
fn open(blob: &[u8], kind: Kind, fingerprint: u64) -> Result<&[u8]> {
    let le64 = |at: usize| u64::from_le_bytes(blob[at..at + 8].try_into().expect("8 bytes"));
    if blob.len() < 8 || &blob[..8] != MAGIC {
        return Err(bad("not a swarmcover snapshot", "the magic bytes `SWCSNAP` are missing"));
    }
    if blob.len() < HEADER + TRAILER {
        return Err(bad("truncated", format!("{} bytes, shorter than the {}-byte header and checksum", blob.len(), HEADER + TRAILER)));
    }
    let version = u32::from_le_bytes(blob[8..12].try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(bad("unsupported format version", format!("the blob has version {version}, this build reads version {FORMAT_VERSION}")));
    }
    if blob[12] != kind as u8 {
        return Err(bad("wrong kind", format!("the blob holds {}, expected {}", Kind::name(blob[12]), Kind::name(kind as u8))));
    }
    let len = le64(21);
    let body = (blob.len() - HEADER - TRAILER) as u64;
    if len != body {
        let how = if len > body { "truncated" } else { "trailing bytes" };
        return Err(bad(how, format!("the header announces a {len}-byte payload, the blob carries {body}")));
    }
    let end = blob.len() - TRAILER;
    if fnv1a64(&blob[..end]) != le64(end) {
        return Err(bad("corrupted", "the checksum does not match the contents"));
    }
    if le64(13) != fingerprint {
        return Err(bad("config mismatch", "the snapshot was taken with another scenario config (fingerprints differ)"));
    }
    Ok(&blob[HEADER..end])
}

/// Re-computes the checksum of a blob in place (tests use it to feed payloads that pass the
/// envelope checks to the decoder).
#[doc(hidden)]
pub fn reseal(blob: &mut [u8]) {
    if blob.len() >= HEADER + TRAILER {
        let end = blob.len() - TRAILER;
        let sum = fnv1a64(&blob[..end]);
        blob[end..].copy_from_slice(&sum.to_le_bytes());
    }
}

// ----- codec -----

/// Appends little-endian values to a payload.
#[derive(Default)]
pub(crate) struct Writer(Vec<u8>);

impl Writer {
    /// The payload written so far (for tests).
    #[cfg(test)]
    pub(crate) fn into_bytes(self) -> Vec<u8> {
        self.0
    }
    pub(crate) fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn f64s(&mut self, v: &[f64]) {
        v.iter().for_each(|&x| self.f64(x));
    }
    fn opt_f64(&mut self, v: Option<f64>) {
        self.u8(v.is_some() as u8);
        self.f64(v.unwrap_or(0.0));
    }
    fn bytes(&mut self, v: &[u8]) {
        self.u64(v.len() as u64);
        self.0.extend_from_slice(v);
    }
    /// A length, then the values.
    pub(crate) fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|&x| self.u32(x));
    }
    /// A cell array in the smallest of three encodings, after a tag byte: 0 raw, 1 runs (the
    /// number of runs, then (length u32, value) pairs), 2 deltas (each value minus the previous
    /// one, zigzag LEB128 varints: neighbouring cells are often covered a step apart).
    pub(crate) fn cells<T: Copy + PartialEq + Into<u64>>(&mut self, v: &[T]) {
        let size = std::mem::size_of::<T>();
        let (runs, deltas) = (encode_runs(v), encode_deltas(v));
        let raw_len = v.len() * size;
        if raw_len <= runs.len().min(deltas.len()) {
            self.u8(0);
            v.iter().for_each(|&x| self.0.extend_from_slice(&x.into().to_le_bytes()[..size]));
        } else if runs.len() <= deltas.len() {
            self.u8(1);
            self.0.extend_from_slice(&runs);
        } else {
            self.u8(2);
            self.0.extend_from_slice(&deltas);
        }
    }
}

fn encode_runs<T: Copy + PartialEq + Into<u64>>(v: &[T]) -> Vec<u8> {
    let size = std::mem::size_of::<T>();
    let (mut out, mut runs, mut i) = (vec![0u8; 8], 0u64, 0);
    while i < v.len() {
        let mut j = i + 1;
        while j < v.len() && v[j] == v[i] && j - i < u32::MAX as usize {
            j += 1;
        }
        out.extend_from_slice(&((j - i) as u32).to_le_bytes());
        out.extend_from_slice(&v[i].into().to_le_bytes()[..size]);
        runs += 1;
        i = j;
    }
    out[..8].copy_from_slice(&runs.to_le_bytes());
    out
}

fn encode_deltas<T: Copy + Into<u64>>(v: &[T]) -> Vec<u8> {
    let mut out = Vec::with_capacity(v.len());
    let mut prev = 0i64;
    for &x in v {
        // Wrapping: u64 cells (bit-plane words) use the whole range, read back as i64.
        let x = x.into() as i64;
        let d = x.wrapping_sub(prev);
        prev = x;
        let mut z = ((d << 1) ^ (d >> 63)) as u64;
        while z >= 0x80 {
            out.push((z as u8) | 0x80);
            z >>= 7;
        }
        out.push(z as u8);
    }
    out
}

/// Reads a payload; every read is bounds-checked and names its section on failure.
pub(crate) struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(buf: &'a [u8]) -> Reader<'a> {
        Reader { buf, at: 0 }
    }
    /// An error about section `what` at the current offset.
    pub(crate) fn bad(&self, what: &str, message: &str) -> Error {
        bad(&format!("bad section `{what}` at payload byte {}", self.at), message)
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if n > self.buf.len() - self.at {
            return Err(bad("truncated payload", format!("needed {n} bytes at payload byte {}, {} left", self.at, self.buf.len() - self.at)));
        }
        let s = &self.buf[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn left(&self) -> usize {
        self.buf.len() - self.at
    }
    pub(crate) fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    pub(crate) fn flag(&mut self, what: &str) -> Result<bool> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(self.bad(what, &format!("flag byte {v} is neither 0 nor 1"))),
        }
    }
    pub(crate) fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    pub(crate) fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    fn u128(&mut self) -> Result<u128> {
        Ok(u128::from_le_bytes(self.take(16)?.try_into().expect("16 bytes")))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn opt_f64(&mut self, what: &str) -> Result<Option<f64>> {
        let some = self.flag(what)?;
        let v = self.f64()?;
        Ok(some.then_some(v))
    }
    /// A length that must be `expected` (the reader's own size, not the blob's).
    fn len_eq(&mut self, expected: usize, what: &str) -> Result<()> {
        let n = self.u64()?;
        if n != expected as u64 {
            return Err(self.bad(what, &format!("holds {n} values, this world has {expected}")));
        }
        Ok(())
    }
    /// A length of at most `max` items of `item` bytes each, also bounded by the bytes left.
    fn len_at_most(&mut self, max: usize, item: usize, what: &str) -> Result<usize> {
        let n = self.u64()?;
        if n > max as u64 || n > (self.left() / item.max(1)) as u64 {
            return Err(self.bad(what, &format!("a length of {n} is out of range")));
        }
        Ok(n as usize)
    }
    fn bytes(&mut self, what: &str) -> Result<&'a [u8]> {
        let n = self.len_at_most(usize::MAX, 1, what)?;
        self.take(n)
    }
    /// A length-prefixed list of at most `max` u32.
    pub(crate) fn u32s(&mut self, max: usize, what: &str) -> Result<Vec<u32>> {
        let n = self.len_at_most(max, 4, what)?;
        (0..n).map(|_| self.u32()).collect()
    }
    /// `n` f64 without a length prefix (the caller knows `n`).
    fn f64s<const K: usize>(&mut self) -> Result<[f64; K]> {
        let mut a = [0.0; K];
        for v in a.iter_mut() {
            *v = self.f64()?;
        }
        Ok(a)
    }
    /// A cell array of exactly `expected` values written by [`Writer::cells`].
    pub(crate) fn cells<T: Copy + TryFrom<u64>>(&mut self, expected: usize, what: &str) -> Result<Vec<T>> {
        let size = std::mem::size_of::<T>();
        let tag = self.u8()?;
        let mut out = Vec::with_capacity(expected);
        match tag {
            0 => {
                let raw = self.take(expected * size)?;
                for c in raw.chunks_exact(size) {
                    let mut b = [0u8; 8];
                    b[..size].copy_from_slice(c);
                    out.push(self.fit(u64::from_le_bytes(b), what)?);
                }
            }
            1 => self.runs(&mut out, expected, size, what)?,
            2 => self.deltas(&mut out, expected, what)?,
            t => return Err(self.bad(what, &format!("unknown cell encoding {t}"))),
        }
        Ok(out)
    }
    fn fit<T: TryFrom<u64>>(&self, v: u64, what: &str) -> Result<T> {
        T::try_from(v).map_err(|_| self.bad(what, &format!("value {v} does not fit a cell")))
    }
    /// Runs that must add up to exactly `expected` values.
    fn runs<T: Copy + TryFrom<u64>>(&mut self, out: &mut Vec<T>, expected: usize, size: usize, what: &str) -> Result<()> {
        let runs = self.len_at_most(expected, 4 + size, what)?;
        for _ in 0..runs {
            let n = self.u32()? as usize;
            let mut b = [0u8; 8];
            b[..size].copy_from_slice(self.take(size)?);
            let v: T = self.fit(u64::from_le_bytes(b), what)?;
            if n == 0 || n > expected - out.len() {
                return Err(self.bad(what, "a run is empty or overruns the array"));
            }
            out.extend(std::iter::repeat_n(v, n));
        }
        if out.len() != expected {
            return Err(self.bad(what, &format!("the runs cover {} of {expected} values", out.len())));
        }
        Ok(())
    }
    /// `expected` zigzag varint deltas; every value must fit the cell type.
    fn deltas<T: Copy + TryFrom<u64>>(&mut self, out: &mut Vec<T>, expected: usize, what: &str) -> Result<()> {
        let mut prev = 0i64;
        for _ in 0..expected {
            let mut z = 0u64;
            for shift in (0..64).step_by(7) {
                let b = self.u8()?;
                z |= ((b & 0x7f) as u64) << shift;
                if b & 0x80 == 0 {
                    break;
                }
                if shift >= 63 {
                    return Err(self.bad(what, "a varint is longer than 10 bytes"));
                }
            }
            let d = ((z >> 1) as i64) ^ -((z & 1) as i64);
            // The encoder's wrapping arithmetic: a u64 value at or above 2⁶³ is a negative i64
            // here; for narrower cells `fit` rejects whatever leaves their range.
            let v = prev.wrapping_add(d);
            out.push(self.fit(v as u64, what)?);
            prev = v;
        }
        Ok(())
    }
}

fn put_rng(w: &mut Writer, r: &SimRng) {
    let (seed, stream, pos) = r.parts();
    w.0.extend_from_slice(&seed);
    w.u64(stream);
    w.0.extend_from_slice(&pos.to_le_bytes());
}

fn get_rng(r: &mut Reader<'_>) -> Result<SimRng> {
    let seed: [u8; 32] = r.take(32)?.try_into().expect("32 bytes");
    let stream = r.u64()?;
    let pos = r.u128()?;
    Ok(SimRng::from_parts(seed, stream, pos))
}

// ----- one world -----

/// The drones' state (all vectors of the world's length N).
#[derive(Debug)]
struct DroneState {
    active: Vec<bool>,
    states: Vec<[f64; 3]>,
    velocities: Vec<[f64; 3]>,
    footprints: Vec<Rect>,
    xy: Vec<[f64; 2]>,
    bandwidth_kbps: Vec<f64>,
    ref_alt_m: Vec<f64>,
    qualities: Vec<f64>,
}

/// The state of a running (or finished) episode.
#[derive(Debug)]
struct EpisodeState {
    episode_rng: SimRng,
    step_count: u64,
    drones: DroneState,
    raster: RasterState,
    metrics: Metrics,
    last: StepInfo,
    /// The rules' episode state ([`crate::scenario::Rules::episode_state_len`] values each).
    rules: Vec<f64>,
    done: bool,
}

/// A decoded, checked world snapshot; [`World::apply_snapshot`] installs it.
#[derive(Debug)]
pub struct WorldState {
    max_cycles: u64,
    rng: SimRng,
    episode: Option<EpisodeState>,
    shell: Vec<u8>,
}

impl WorldState {
    /// The caller's opaque section.
    pub fn shell(&self) -> &[u8] {
        &self.shell
    }
}

fn put_phase(w: &mut Writer, p: Phase) {
    w.u8(match p {
        Phase::NeedsReset => 0,
        Phase::Running => 1,
        Phase::Done => 2,
    });
}

fn put_drones(w: &mut Writer, s: &crate::sim::Sim) {
    for k in 0..s.cfg.n_drones {
        w.u8(s.active[k] as u8);
        w.f64s(&s.states[k]);
        w.f64s(&s.velocities[k]);
        let f = &s.footprints[k];
        w.f64s(&[f.x0, f.y0, f.x1, f.y1]);
        w.f64s(&s.xy[k]);
        w.f64s(&[s.bandwidth_kbps[k], s.ref_alt_m[k], s.qualities[k]]);
    }
}

fn get_drones(r: &mut Reader<'_>, world: &World) -> Result<DroneState> {
    let n = world.n_drones();
    let mut d = DroneState {
        active: Vec::with_capacity(n),
        states: Vec::with_capacity(n),
        velocities: Vec::with_capacity(n),
        footprints: Vec::with_capacity(n),
        xy: Vec::with_capacity(n),
        bandwidth_kbps: Vec::with_capacity(n),
        ref_alt_m: Vec::with_capacity(n),
        qualities: Vec::with_capacity(n),
    };
    for _ in 0..n {
        d.active.push(r.flag("drones.active")?);
        let s: [f64; 3] = r.f64s()?;
        check_position(r, world, &s)?;
        d.states.push(s);
        d.velocities.push(r.f64s()?);
        let f: [f64; 4] = r.f64s()?;
        d.footprints.push(Rect { x0: f[0], y0: f[1], x1: f[2], y1: f[3] });
        d.xy.push(r.f64s()?);
        let [b, h, q]: [f64; 3] = r.f64s()?;
        d.bandwidth_kbps.push(b);
        d.ref_alt_m.push(h);
        d.qualities.push(q);
        let all = d.velocities[d.velocities.len() - 1].iter().chain(&f).chain(&d.xy[d.xy.len() - 1]).chain(&[b, h, q]).all(|v| v.is_finite());
        if !all {
            return Err(r.bad("drones", "a velocity, footprint, bandwidth or quality is not finite"));
        }
    }
    Ok(d)
}

/// A drone must be where the dynamics can put it: inside the map's bounds, z in [z_min, z_max].
fn check_position(r: &Reader<'_>, world: &World, s: &[f64; 3]) -> Result<()> {
    let b = world.map().bounds();
    let d = &world.config().drones;
    let inside = (b.x0..=b.x1).contains(&s[0]) && (b.y0..=b.y1).contains(&s[1]) && (d.z_min_m..=d.z_max_m).contains(&s[2]);
    if !inside {
        return Err(r.bad("drones.position", "a drone lies outside the area or the altitude limits"));
    }
    Ok(())
}

fn put_metrics(w: &mut Writer, m: &Metrics) {
    w.u64(m.coverage_curve.len() as u64);
    m.coverage_curve.iter().for_each(|&v| w.u32(v.to_bits()));
    for t in [m.t_90_s, m.t_95_s, m.t_99_s, m.t_target_s] {
        w.opt_f64(t);
    }
    w.f64(m.alt_sq_sum);
    w.u64(m.alt_count);
    w.u64(m.stitch_steps);
    w.f64(m.overlap_sum);
    w.f64(m.min_distance_m);
    w.u64(m.unsafe_steps);
    w.f64(m.path_length_m);
    w.u64(m.geofence_hits);
    w.u64(m.leader_turns);
    w.opt_f64(m.leader_heading_ref);
}

fn get_metrics(r: &mut Reader<'_>, steps: u64) -> Result<Metrics> {
    // One curve point per step: the length is the step count, bounded by the bytes left.
    let n = r.len_at_most(usize::MAX, 4, "metrics.coverage_curve")?;
    if n as u64 != steps {
        return Err(r.bad("metrics.coverage_curve", &format!("{n} points for {steps} steps")));
    }
    let curve = (0..n).map(|_| r.u32().map(f32::from_bits)).collect::<Result<Vec<f32>>>()?;
    let mut t = [None; 4];
    for v in t.iter_mut() {
        *v = r.opt_f64("metrics.times")?;
    }
    Ok(Metrics {
        coverage_curve: curve,
        t_90_s: t[0],
        t_95_s: t[1],
        t_99_s: t[2],
        t_target_s: t[3],
        alt_sq_sum: r.f64()?,
        alt_count: r.u64()?,
        stitch_steps: r.u64()?,
        overlap_sum: r.f64()?,
        min_distance_m: r.f64()?,
        unsafe_steps: r.u64()?,
        path_length_m: r.f64()?,
        geofence_hits: r.u64()?,
        leader_turns: r.u64()?,
        leader_heading_ref: r.opt_f64("metrics.leader_heading")?,
    })
}

fn put_info(w: &mut Writer, i: &StepInfo) {
    w.f64s(&[i.reward, i.new_area_m2, i.quality_gain_m2, i.coverage_fraction, i.mean_quality, i.min_distance_m, i.altitude_rms_error_m]);
    w.u64(i.unsafe_pairs as u64);
    w.u64(i.geofence_hits as u64);
    for b in [i.stitchable, i.terminated, i.truncated] {
        w.u8(b as u8);
    }
}

fn get_info(r: &mut Reader<'_>, n_drones: usize) -> Result<StepInfo> {
    let f: [f64; 7] = r.f64s()?;
    let unsafe_pairs = r.u64()?;
    let geofence_hits = r.u64()?;
    if unsafe_pairs > (n_drones * n_drones) as u64 || geofence_hits > n_drones as u64 {
        return Err(r.bad("last_info", "a count exceeds the swarm"));
    }
    Ok(StepInfo {
        reward: f[0],
        new_area_m2: f[1],
        quality_gain_m2: f[2],
        coverage_fraction: f[3],
        mean_quality: f[4],
        min_distance_m: f[5],
        altitude_rms_error_m: f[6],
        unsafe_pairs: unsafe_pairs as usize,
        geofence_hits: geofence_hits as usize,
        stitchable: r.flag("last_info")?,
        terminated: r.flag("last_info")?,
        truncated: r.flag("last_info")?,
    })
}

/// Writes a world's payload (without the envelope).
fn put_world(w: &mut Writer, world: &World, shell: &[u8]) {
    put_phase(w, world.phase);
    w.u64(world.max_cycles);
    put_rng(w, &world.sim.rng);
    if world.phase != Phase::NeedsReset {
        let s = &world.sim;
        put_rng(w, &s.episode_rng);
        w.u64(s.step_count);
        put_drones(w, s);
        s.raster.save_state(w);
        put_metrics(w, &world.metrics);
        put_info(w, &world.last);
        put_rules(w, world);
    }
    w.bytes(shell);
}

/// Reads a world's payload, checked against `world`.
fn get_world(r: &mut Reader<'_>, world: &World) -> Result<WorldState> {
    let phase = r.u8()?;
    if phase > 2 {
        return Err(r.bad("phase", &format!("{phase} is not a phase (0 needs reset, 1 running, 2 done)")));
    }
    let max_cycles = r.u64()?;
    if max_cycles < 1 {
        return Err(r.bad("max_cycles", "must be at least 1"));
    }
    let rng = get_rng(r)?;
    let episode = if phase == 0 { None } else { Some(get_episode(r, world, phase == 2)?) };
    let shell = r.bytes("shell")?.to_vec();
    Ok(WorldState { max_cycles, rng, episode, shell })
}

fn get_episode(r: &mut Reader<'_>, world: &World, done: bool) -> Result<EpisodeState> {
    let episode_rng = get_rng(r)?;
    let step_count = r.u64()?;
    if step_count > u32::MAX as u64 {
        return Err(r.bad("step_count", "exceeds the raster's step range"));
    }
    let drones = get_drones(r, world)?;
    let raster = world.sim.raster.load_state(r)?;
    let metrics = get_metrics(r, step_count)?;
    let last = get_info(r, world.n_drones())?;
    let rules = get_rules(r, world)?;
    Ok(EpisodeState { episode_rng, step_count, drones, raster, metrics, last, rules, done })
}

/// The rules' episode state, no length prefix (the world's rules fix it; none for the paper's
/// scenario, whose snapshots are unchanged by this section).
fn put_rules(w: &mut Writer, world: &World) {
    let mut v = Vec::new();
    for r in &world.rules {
        r.save_episode_state(&mut v);
    }
    w.f64s(&v);
}

fn get_rules(r: &mut Reader<'_>, world: &World) -> Result<Vec<f64>> {
    let n: usize = world.rules.iter().map(|x| x.episode_state_len()).sum();
    if r.left() < 8 * n {
        return Err(r.bad("rules", "the rules' episode state is cut short"));
    }
    let v: Vec<f64> = (0..n).map(|_| r.f64()).collect::<Result<_>>()?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(r.bad("rules", "a value of the rules' episode state is not finite"));
    }
    Ok(v)
}

fn end_of(r: &Reader<'_>) -> Result<()> {
    if r.left() != 0 {
        return Err(bad("trailing bytes", format!("{} bytes after the last section", r.left())));
    }
    Ok(())
}

impl World {
    /// This world's snapshot (see the [module docs](crate::snapshot)); `shell` is an opaque
    /// section for the caller, returned by [`World::restore`].
    pub fn snapshot(&self, shell: &[u8]) -> Vec<u8> {
        let mut w = Writer::default();
        put_world(&mut w, self, shell);
        seal(Kind::World, config_fingerprint(&self.sim.cfg), &w.0)
    }

    /// Decodes and checks a snapshot of this world's config without changing the world.
    pub fn decode_snapshot(&self, blob: &[u8]) -> Result<WorldState> {
        let mut r = Reader::new(open(blob, Kind::World, config_fingerprint(&self.sim.cfg))?);
        let s = get_world(&mut r, self)?;
        end_of(&r)?;
        Ok(s)
    }

    /// Restores a snapshot taken by [`World::snapshot`] of a world with the same config; returns
    /// its shell section. On error the world is unchanged.
    pub fn restore(&mut self, blob: &[u8]) -> Result<Vec<u8>> {
        let mut s = self.decode_snapshot(blob)?;
        let shell = std::mem::take(&mut s.shell);
        self.apply_snapshot(s);
        Ok(shell)
    }

    /// Installs a decoded snapshot (infallible: [`World::decode_snapshot`] checked it).
    pub fn apply_snapshot(&mut self, s: WorldState) {
        match s.episode {
            None => self.phase = Phase::NeedsReset,
            Some(e) => self.apply_episode(e),
        }
        self.max_cycles = s.max_cycles;
        *self.sim.rng = s.rng;
    }

    /// Replays the episode's reset from its starting RNG (field, map, rules), then overwrites
    /// the dynamic state.
    fn apply_episode(&mut self, e: EpisodeState) {
        *self.sim.rng = e.episode_rng;
        self.reset(None);
        let s = &mut self.sim;
        s.step_count = e.step_count;
        let d = e.drones;
        (s.active, s.states, s.velocities, s.footprints, s.xy) = (d.active, d.states, d.velocities, d.footprints, d.xy);
        (s.bandwidth_kbps, s.ref_alt_m, s.qualities) = (d.bandwidth_kbps, d.ref_alt_m, d.qualities);
        s.raster.apply_state(e.raster);
        s.refresh_roles();
        s.refresh_geometry();
        self.metrics = e.metrics;
        // The blob keeps the last step's team reward, not its per-drone split.
        self.agent_rewards.fill(e.last.reward);
        self.last = e.last;
        let mut rest = &e.rules[..];
        for r in self.rules.iter_mut() {
            let (mine, tail) = rest.split_at(r.episode_state_len());
            r.load_episode_state(mine);
            rest = tail;
        }
        for r in self.rules.iter_mut() {
            r.on_restore(&mut self.sim);
        }
        self.measure();
        self.phase = if e.done { Phase::Done } else { Phase::Running };
    }
}

// ----- batches -----

fn put_slot(w: &mut Writer, s: &Slot) {
    w.u64(s.base);
    w.u64(s.index);
    w.u64(s.episode_seed);
    w.u64(s.episodes);
    let m = s.last_metrics.as_ref().map(|m| serde_json::to_vec(m).expect("metrics serialise"));
    w.u8(m.is_some() as u8);
    w.bytes(m.as_deref().unwrap_or(&[]));
}

fn get_slot(r: &mut Reader<'_>) -> Result<Slot> {
    let base = r.u64()?;
    let index = r.u64()?;
    let episode_seed = r.u64()?;
    let episodes = r.u64()?;
    let has = r.flag("batch.last_metrics")?;
    let json = r.bytes("batch.last_metrics")?;
    let last_metrics = if has {
        Some(serde_json::from_slice::<MetricsReport>(json).map_err(|e| r.bad("batch.last_metrics", &e.to_string()))?)
    } else {
        None
    };
    Ok(Slot { base, index, episode_seed, episodes, last_metrics })
}

impl BatchWorld {
    fn fingerprint(&self) -> u64 {
        config_fingerprint(self.worlds[0].config())
    }

    fn check_env(&self, e: usize) -> Result<()> {
        if e >= self.worlds.len() {
            return Err(Error::argument("env", format!("environment {e} does not exist (the batch has {})", self.worlds.len())));
        }
        Ok(())
    }

    /// A snapshot of environment `e` (its world and its seed stream); `shell` as in
    /// [`World::snapshot`].
    pub fn snapshot_env(&self, e: usize, shell: &[u8]) -> Result<Vec<u8>> {
        self.check_env(e)?;
        let mut w = Writer::default();
        put_slot(&mut w, &self.slots[e]);
        put_world(&mut w, &self.worlds[e], shell);
        Ok(seal(Kind::BatchEnv, self.fingerprint(), &w.0))
    }

    /// Restores environment `e` from [`BatchWorld::snapshot_env`] (of any environment of a
    /// batch with the same config); returns the shell. On error the batch is unchanged.
    pub fn restore_env(&mut self, e: usize, blob: &[u8]) -> Result<Vec<u8>> {
        self.check_env(e)?;
        let mut r = Reader::new(open(blob, Kind::BatchEnv, self.fingerprint())?);
        let slot = get_slot(&mut r)?;
        let mut s = get_world(&mut r, &self.worlds[e])?;
        end_of(&r)?;
        self.slots[e] = slot;
        let shell = std::mem::take(&mut s.shell);
        self.worlds[e].apply_snapshot(s);
        Ok(shell)
    }

    /// A snapshot of every environment; `shell` is one opaque section for the whole batch.
    pub fn snapshot(&self, shell: &[u8]) -> Vec<u8> {
        let mut w = Writer::default();
        w.u64(self.worlds.len() as u64);
        for (world, slot) in self.worlds.iter().zip(&self.slots) {
            put_slot(&mut w, slot);
            put_world(&mut w, world, &[]);
        }
        w.bytes(shell);
        seal(Kind::Batch, self.fingerprint(), &w.0)
    }

    /// Restores every environment from [`BatchWorld::snapshot`] of a batch of the same size
    /// and config; returns the shell. Everything is decoded and checked before anything
    /// changes, so on error the batch is unchanged.
    pub fn restore(&mut self, blob: &[u8]) -> Result<Vec<u8>> {
        let mut r = Reader::new(open(blob, Kind::Batch, self.fingerprint())?);
        r.len_eq(self.worlds.len(), "batch.num_envs")?;
        let mut decoded = Vec::with_capacity(self.worlds.len());
        for world in &self.worlds {
            let slot = get_slot(&mut r)?;
            decoded.push((slot, get_world(&mut r, world)?));
        }
        let shell = r.bytes("shell")?.to_vec();
        end_of(&r)?;
        for ((slot, s), (world, dst)) in decoded.into_iter().zip(self.worlds.iter_mut().zip(self.slots.iter_mut())) {
            *dst = slot;
            world.apply_snapshot(s);
        }
        Ok(shell)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every cell array round-trips, in no more than its raw size plus the tag byte.
    #[test]
    fn cell_encodings_round_trip_and_never_exceed_raw() {
        let mut rng = SimRng::seed_from_u64(1);
        let arrays: Vec<Vec<u32>> = vec![
            vec![],
            vec![7; 1000],
            (0..1000).collect(),
            (0..1000).map(|_| rng.next_u64() as u32).collect(),
            (0..1000).map(|i| if i % 3 == 0 { u32::MAX } else { i / 10 }).collect(),
        ];
        for v in &arrays {
            let mut w = Writer::default();
            w.cells(v);
            assert!(w.0.len() <= 4 * v.len() + 1, "{} bytes for {} values", w.0.len(), v.len());
            let mut r = Reader::new(&w.0);
            assert_eq!(&r.cells::<u32>(v.len(), "t").unwrap(), v);
            assert_eq!(r.left(), 0);
        }
    }

    /// Bit-plane words use the whole u64 range: words with the top bit set, as a covered
    /// strip's often are, round-trip through the delta encoding too (they were once refused as
    /// "a delta leaves the value range"). Narrower cells still refuse values outside theirs.
    #[test]
    fn u64_words_round_trip_through_deltas() {
        let v: Vec<u64> = (0..200u64).map(|i| (i * 0x9E37_79B9_7F4A_7C15) | (1 << 63) >> (i % 2)).collect();
        let deltas = encode_deltas(&v);
        let mut buf = vec![2u8];
        buf.extend_from_slice(&deltas);
        assert_eq!(Reader::new(&buf).cells::<u64>(v.len(), "t").unwrap(), v);
        let mut w = Writer::default();
        w.cells(&v);
        assert_eq!(Reader::new(&w.0).cells::<u64>(v.len(), "t").unwrap(), v);
        let big: Vec<u64> = vec![u64::from(u32::MAX) + 1, 0];
        let mut buf = vec![2u8];
        buf.extend_from_slice(&encode_deltas(&big));
        assert!(Reader::new(&buf).cells::<u32>(2, "t").is_err());
    }
}
