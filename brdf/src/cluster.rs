//! Projection of every valid sample into ISF space, per channel, and clustering with a
//! median per cluster (SPEC §3): exact grid classes for MERL, a configurable (r, s)
//! quantization otherwise. Filtering happens only inside a cluster, never across
//! neighbours. Also extracts the two boundary axes and per-cluster statistics.

use rayon::prelude::*;

use crate::error::{BrdfError, CHANNEL_NAMES, Result};
use crate::isf::Stark;
use crate::measurement::Measurement;
use crate::merl::{self, MerlBrdf};
use crate::text::SampleSet;

/// One cluster of samples sharing (almost) the same (r, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cluster {
    pub r: f64,
    pub s: f64,
    /// Median σ of the members.
    pub sigma: f64,
    pub count: u32,
    /// Median absolute deviation of the members' σ.
    pub spread: f64,
}

/// Every valid raw sample of a channel in ISF space.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawSamples {
    /// (r, s) of each sample; empty for exact grid classes, where a sample sits
    /// exactly at its cluster's (r, s).
    pub r: Vec<f64>,
    pub s: Vec<f64>,
    pub sigma: Vec<f64>,
    /// Index of the sample's cluster.
    pub cluster: Vec<u32>,
}

/// The clustered ISF data of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelData {
    pub clusters: Vec<Cluster>,
    pub raw: RawSamples,
    /// Clusters on s = 0, sorted by r (σ_r's data).
    pub r_axis: Vec<u32>,
    /// Clusters on r = 0, sorted by s (σ_s's data).
    pub s_axis: Vec<u32>,
    /// The cluster at (0, 0), when measured.
    pub origin: Option<u32>,
}

/// The clustered ISF data of a measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct IsfData {
    pub channels: [ChannelData; 3],
    /// True when raw samples sit exactly at their cluster's (r, s) (MERL grid classes).
    pub exact_grid: bool,
}

/// Fewest clusters on each boundary axis before the quantization is coarsened.
pub const MIN_AXIS_CLUSTERS: usize = 8;

/// How scattered samples are grouped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClusterSettings {
    /// Quantization step of r and s for scattered data.
    pub quantization: f64,
}

impl Default for ClusterSettings {
    fn default() -> Self {
        ClusterSettings {
            quantization: 1.0 / 256.0,
        }
    }
}

/// A raw valid sample before grouping.
#[derive(Debug, Clone, Copy)]
struct Projected {
    key: u64,
    /// Bit 0: on the s = 0 axis (σ_r's data); bit 1: on the r = 0 axis (σ_s's data).
    axes: u8,
    r: f64,
    s: f64,
    sigma: f64,
}

impl IsfData {
    /// Projects and clusters a measurement.
    pub fn from_measurement(m: &Measurement, settings: ClusterSettings) -> Result<IsfData> {
        match m {
            Measurement::Merl(merl) => Ok(Self::from_merl(merl)),
            Measurement::Samples(set) => Self::from_samples_adaptive(set, settings),
        }
    }

    /// Scattered samples, with the quantization coarsened (doubled, up to 1/16) while
    /// either boundary axis holds fewer than [`MIN_AXIS_CLUSTERS`] clusters: sparse
    /// measurements (a few thousand gonioreflectometer samples) have too few samples
    /// exactly on s = 0 or r = 0 for the curves form at a fine step.
    pub fn from_samples_adaptive(set: &SampleSet, settings: ClusterSettings) -> Result<IsfData> {
        let mut q = settings.quantization;
        loop {
            let data = Self::from_samples(set, ClusterSettings { quantization: q })?;
            let sparse = data
                .channels
                .iter()
                .any(|ch| ch.r_axis.len().min(ch.s_axis.len()) < MIN_AXIS_CLUSTERS);
            if !sparse || q * 2.0 > 1.0 / 16.0 {
                return Ok(data);
            }
            q *= 2.0;
        }
    }

    /// MERL: exact grid classes. (r, s) depends on (i, j, cos²φ_d), so bins k and
    /// 180 − k coincide; on θ_h = 0 (s = 0) every φ_d coincides, and so on θ_d = 0 (r = 0).
    /// Keys are dense integers, so grouping is a counting sort: linear in the samples.
    pub fn from_merl(m: &MerlBrdf) -> IsfData {
        let keys = MerlKeys::new();
        let geometry = keys.geometry();
        // Channels are independent: group them in parallel.
        let grouped: Vec<ChannelData> = (0..3)
            .into_par_iter()
            .map(|c| keys.group_channel(m, c, &geometry))
            .collect();
        let channels: [ChannelData; 3] = grouped
            .try_into()
            .unwrap_or_else(|_| unreachable!("three channels"));
        IsfData {
            channels,
            exact_grid: true,
        }
    }

    /// Scattered samples: clusters are the cells of a quantization of (r, s).
    pub fn from_samples(set: &SampleSet, settings: ClusterSettings) -> Result<IsfData> {
        let q = settings.quantization;
        if !(q.is_finite() && q > 0.0 && q <= 0.5) {
            return Err(BrdfError::param(
                "quantization",
                format!("{q} must be in (0, 0.5]"),
            ));
        }
        let cells = (1.0 / q).ceil() as u64 + 1;
        let geometry: Vec<Option<(f64, f64, f64)>> = set
            .samples
            .iter()
            .map(|smp| {
                let (l, v) = (smp.dir_in(), smp.dir_out());
                if l.z <= 0.0 || v.z <= 0.0 {
                    return None;
                }
                let st = Stark::from_directions(l, v);
                Some((st.r.max(0.0), st.s.max(0.0), l.z * v.z))
            })
            .collect();
        let channels: [ChannelData; 3] = std::array::from_fn(|c| {
            let projected: Vec<Projected> = set
                .samples
                .iter()
                .zip(&geometry)
                .filter_map(|(smp, g)| {
                    let (r, s, t) = (*g)?;
                    let rho = smp.rgb[c];
                    if rho < 0.0 {
                        return None;
                    }
                    let (ri, si) = ((r / q).round() as u64, (s / q).round() as u64);
                    Some(Projected {
                        key: ri * cells + si,
                        axes: axis_bits(si == 0, ri == 0),
                        r,
                        s,
                        sigma: t * rho,
                    })
                })
                .collect();
            group(projected)
        });
        for (c, ch) in channels.iter().enumerate() {
            if ch.clusters.is_empty() {
                return Err(BrdfError::AllInvalid {
                    channel: CHANNEL_NAMES[c],
                });
            }
        }
        Ok(IsfData {
            channels,
            exact_grid: false,
        })
    }
}

/// Groups projected samples by key (sorted, so the order is deterministic), takes the
/// median and MAD per group, and finds the axes. Cluster (r, s) is the members' mean.
fn group(mut projected: Vec<Projected>) -> ChannelData {
    projected.sort_by(|a, b| a.key.cmp(&b.key).then(a.sigma.total_cmp(&b.sigma)));
    let mut clusters = Vec::new();
    let mut flags = Vec::new();
    let mut raw = RawSamples::default();
    let mut scratch = Vec::new();
    let mut values = Vec::new();
    let mut start = 0;
    while start < projected.len() {
        let key = projected[start].key;
        let end = start + projected[start..].partition_point(|p| p.key == key);
        let members = &projected[start..end];
        let id = clusters.len() as u32;
        let n = members.len() as f64;
        let r = members.iter().map(|p| p.r).sum::<f64>() / n;
        let s = members.iter().map(|p| p.s).sum::<f64>() / n;
        values.clear();
        values.extend(members.iter().map(|p| p.sigma));
        clusters.push(summarise(r, s, &values, &mut scratch));
        flags.push(members[0].axes);
        for p in members {
            raw.r.push(p.r);
            raw.s.push(p.s);
            raw.sigma.push(p.sigma);
            raw.cluster.push(id);
        }
        start = end;
    }
    finish(clusters, flags, raw)
}

/// Median and MAD of members sorted by σ.
fn summarise(r: f64, s: f64, sorted: &[f64], scratch: &mut Vec<f64>) -> Cluster {
    let sigma = median_of_sorted(sorted);
    scratch.clear();
    scratch.extend(sorted.iter().map(|v| (v - sigma).abs()));
    scratch.sort_by(f64::total_cmp);
    Cluster {
        r,
        s,
        sigma,
        count: sorted.len() as u32,
        spread: median_of_sorted(scratch),
    }
}

/// Finds the two axes (sorted along them) and the origin from per-cluster axis bits.
fn finish(clusters: Vec<Cluster>, flags: Vec<u8>, raw: RawSamples) -> ChannelData {
    let mut r_axis: Vec<u32> = (0..clusters.len() as u32)
        .filter(|&id| flags[id as usize] & 1 != 0)
        .collect();
    let mut s_axis: Vec<u32> = (0..clusters.len() as u32)
        .filter(|&id| flags[id as usize] & 2 != 0)
        .collect();
    r_axis.sort_by(|&a, &b| clusters[a as usize].r.total_cmp(&clusters[b as usize].r));
    s_axis.sort_by(|&a, &b| clusters[a as usize].s.total_cmp(&clusters[b as usize].s));
    let origin = flags.iter().position(|&f| f == 3).map(|id| id as u32);
    ChannelData {
        clusters,
        raw,
        r_axis,
        s_axis,
        origin,
    }
}

fn axis_bits(on_s_zero: bool, on_r_zero: bool) -> u8 {
    u8::from(on_s_zero) | (u8::from(on_r_zero) << 1)
}

fn median_of_sorted(v: &[f64]) -> f64 {
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

/// MERL's bins grouped by symmetry class: a key per (θ_h, θ_d, φ_d class), where φ_d and
/// π − φ_d (and every φ_d on an axis) share a class, with the bins' sines and cosines
/// tabulated once.
struct MerlKeys {
    th: Vec<(f64, f64)>,
    td: Vec<(f64, f64)>,
    cos_pd: Vec<f64>,
}

/// φ_d classes of a MERL key: φ_d and π − φ_d share one.
const K_CLASSES: usize = merl::PHI_D_RES / 2 + 1;
/// Keys of the MERL grid.
const KEYS: usize = merl::THETA_H_RES * merl::THETA_D_RES * K_CLASSES;

impl MerlKeys {
    fn new() -> MerlKeys {
        let sc = |a: f64| a.sin_cos();
        MerlKeys {
            th: (0..merl::THETA_H_RES)
                .map(|i| sc(merl::theta_h_rad(i)))
                .collect(),
            td: (0..merl::THETA_D_RES)
                .map(|j| sc(merl::theta_d_rad(j)))
                .collect(),
            cos_pd: (0..merl::PHI_D_RES)
                .map(|k| merl::phi_d_rad(k).cos())
                .collect(),
        }
    }

    fn key_of(i: usize, j: usize, k: usize) -> usize {
        let (ki, kj, kk) = if i == 0 || j == 0 {
            (i, j, 0)
        } else {
            (i, j, k.min(merl::PHI_D_RES - k))
        };
        (ki * merl::THETA_D_RES + kj) * K_CLASSES + kk
    }

    /// Per bin: its key and t = (n·l)(n·v), or None below the horizon. With l = R_y(θ_h)·d:
    /// n·l = cosθ_h cosθ_d − sinθ_h sinθ_d cosφ_d, n·v = cosθ_h cosθ_d + sinθ_h sinθ_d cosφ_d.
    fn geometry(&self) -> Vec<Option<(u32, f64)>> {
        (0..merl::SAMPLES)
            .into_par_iter()
            .map(|idx| {
                let (i, j, k) = merl::unindex(idx);
                let ((sh, ch), (sd, cd)) = (self.th[i], self.td[j]);
                let (a, b) = (ch * cd, sh * sd * self.cos_pd[k]);
                let (nl, nv) = (a - b, a + b);
                if nl <= 0.0 || nv <= 0.0 {
                    return None;
                }
                Some((MerlKeys::key_of(i, j, k) as u32, nl * nv))
            })
            .collect()
    }

    /// A key's Stark coordinates and axis bits.
    fn coords(&self, key: usize) -> (Stark, u8) {
        let (ij, kk) = (key / K_CLASSES, key % K_CLASSES);
        let (ki, kj) = (ij / merl::THETA_D_RES, ij % merl::THETA_D_RES);
        // Stark::from_half_diff from the tables, the same products in the same order:
        // s = sin²θ_h, r = sin²θ_d·(cos²θ_h + sin²θ_h·cos²φ_d).
        let ((sh, ch), (sd, _), cp) = (self.th[ki], self.td[kj], self.cos_pd[kk]);
        let (s, r) = (sh * sh, sd * sd * (ch * ch + sh * sh * cp * cp));
        (
            Stark {
                r,
                s,
                t: 1.0 - r - s,
            },
            axis_bits(ki == 0, kj == 0),
        )
    }

    /// Channel `c`'s valid samples σ = t·ρ, grouped by key (a counting sort), one
    /// cluster per non-empty key.
    fn group_channel(
        &self,
        m: &MerlBrdf,
        c: usize,
        geometry: &[Option<(u32, f64)>],
    ) -> ChannelData {
        let mut counts = vec![0u32; KEYS + 1];
        for (idx, g) in geometry.iter().enumerate() {
            if let (Some((key, _)), Some(_)) = (g, m.value(c, idx)) {
                counts[*key as usize + 1] += 1;
            }
        }
        for key in 0..KEYS {
            counts[key + 1] += counts[key];
        }
        let total = counts[KEYS] as usize;
        let mut sigma = vec![0.0f64; total];
        let mut cursor = counts.clone();
        for (idx, g) in geometry.iter().enumerate() {
            if let (Some((key, t)), Some(rho)) = (g, m.value(c, idx)) {
                let slot = &mut cursor[*key as usize];
                sigma[*slot as usize] = t * rho;
                *slot += 1;
            }
        }
        let mut clusters = Vec::new();
        let mut flags = Vec::new();
        let mut raw = RawSamples::default();
        raw.sigma.reserve(total);
        let mut scratch = Vec::new();
        for key in 0..KEYS {
            let (lo, hi) = (counts[key] as usize, counts[key + 1] as usize);
            if lo == hi {
                continue;
            }
            let members = &mut sigma[lo..hi];
            members.sort_by(f64::total_cmp);
            let (st, bits) = self.coords(key);
            let id = clusters.len() as u32;
            clusters.push(summarise(st.r, st.s, members, &mut scratch));
            flags.push(bits);
            raw.sigma.extend_from_slice(members);
            raw.cluster.extend(std::iter::repeat_n(id, members.len()));
        }
        finish(clusters, flags, raw)
    }
}
