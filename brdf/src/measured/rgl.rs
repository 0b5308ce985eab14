//! EPFL RGL `.bsdf` files (Dupuy & Jakob 2018, "An adaptive parameterization for
//! efficient material acquisition and rendering"): the tensor-file container and the
//! isotropic RGB BRDF it holds, evaluated as EPFL's reference loader (`powitacq_rgb`)
//! does:
//!
//!   S(ωi, ωo) = max(0, rgb(vndf⁻¹(u_m))) · ndf(u_m) / (4 · sigma(u_i)),
//!
//! with u = (√(2θ/π), (φ + π)/2π) and, for isotropic files, the half vector's azimuth
//! taken relative to φ_i. `vndf⁻¹` inverts a marginal–conditional warp of a bilinear
//! density; `rgb`, `ndf` and `sigma` are bilinear interpolants, all linearly
//! interpolated in the incident angles they are tabulated over. The factor
//! ndf/(4·sigma) is applied only when the file's `jacobian` flag is set (or absent, as
//! in powitacq, which always applies it), as Mitsuba 3's `measured` plugin does.
//!
//! **S is not the BRDF: it is fr(ωi, ωo)·cos θ_o.** It carries the foreshortening of
//! ωo, as every value of Mitsuba's `BSDF::eval` does (its `measured` plugin returns S
//! unchanged, and its importance sampler's weight S/pdf is a throughput). So
//! [`RglBrdf::eval`] returns fr = S / cos θ_o in sr⁻¹ and [`RglBrdf::eval_cosine`]
//! returns S. Imports before [`IMPORT_VERSION`] 2 took S for fr; the harness in
//! `tests/reference/` renders both against Mitsuba 3 and shows which is right.
//!
//! The container: `tensor_file\0`, version (1, 0), a u32 field count, then per field a
//! u16 name length and name, u16 rank, u8 dtype, u64 byte offset and u64 extents; all
//! little-endian.

use crate::error::{BrdfError, Result};
use crate::geometry::Vec3;

pub(super) const MAGIC: &[u8; 12] = b"tensor_file\0";

/// The version of the RGL import, recorded in every measurement's and fit's provenance
/// (the conversion note, `rgl import v2: …`). Version 1 (no marker) took the reference
/// loader's value S = fr·cos θ_o for fr; materials fitted from it are of the wrong BRDF.
pub const IMPORT_VERSION: u32 = 2;
const FORMAT: &str = "RGL .bsdf";

fn bad(at: impl Into<String>, message: impl Into<String>) -> BrdfError {
    BrdfError::Malformed {
        format: FORMAT,
        at: at.into(),
        message: message.into(),
    }
}

/// True when the bytes start like a tensor file.
pub fn sniff(head: &[u8]) -> bool {
    head.starts_with(MAGIC)
}

/// Element types of tensor fields (Mitsuba's `Struct::Type` numbering).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DType {
    U8 = 1,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F16,
    F32,
    F64,
}

impl DType {
    fn from_u8(v: u8) -> Option<DType> {
        use DType::*;
        [U8, I8, U16, I16, U32, I32, U64, I64, F16, F32, F64]
            .into_iter()
            .find(|d| *d as u8 == v)
    }

    fn size(self) -> u64 {
        match self {
            DType::U8 | DType::I8 => 1,
            DType::U16 | DType::I16 | DType::F16 => 2,
            DType::U32 | DType::I32 | DType::F32 => 4,
            DType::U64 | DType::I64 | DType::F64 => 8,
        }
    }
}

/// One field of a tensor file.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub name: String,
    pub dtype: DType,
    pub shape: Vec<u64>,
    /// Byte range of the data in the file.
    pub offset: u64,
    pub bytes: u64,
}

/// A parsed tensor file: the field table over the file's bytes.
#[derive(Debug, Clone)]
pub struct TensorFile<'a> {
    pub fields: Vec<Field>,
    data: &'a [u8],
}

/// Most fields and largest rank accepted (far above any real file; bounds hostile input).
const MAX_FIELDS: u32 = 256;
const MAX_RANK: u16 = 8;

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|e| *e <= self.data.len())
            .ok_or_else(|| {
                bad(
                    format!("byte {}", self.pos),
                    format!("truncated while reading {what}"),
                )
            })?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.take(1, what)?[0])
    }
    fn u16(&mut self, what: &str) -> Result<u16> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self, what: &str) -> Result<u32> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self, what: &str) -> Result<u64> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
}

impl<'a> TensorFile<'a> {
    /// Parses and bounds-checks the field table.
    pub fn parse(data: &'a [u8]) -> Result<TensorFile<'a>> {
        if !sniff(data) {
            return Err(bad("byte 0", "missing the `tensor_file\\0` header"));
        }
        let mut c = Cursor { data, pos: 12 };
        let version = c.take(2, "the version")?;
        if version != [1, 0] {
            return Err(bad(
                "byte 12",
                format!(
                    "version {}.{} is not supported (1.0 is)",
                    version[0], version[1]
                ),
            ));
        }
        let count = c.u32("the field count")?;
        if count == 0 || count > MAX_FIELDS {
            return Err(bad(
                "byte 14",
                format!("{count} fields; expected 1..={MAX_FIELDS}"),
            ));
        }
        let mut fields = Vec::with_capacity(count as usize);
        for i in 0..count {
            let at = format!("field {i} (byte {})", c.pos);
            let name_len = c.u16("a field name length")?;
            let name = std::str::from_utf8(c.take(name_len as usize, "a field name")?)
                .map_err(|_| bad(&at, "the field name is not UTF-8"))?
                .to_string();
            let at = format!("field {name:?}");
            let rank = c.u16("a field rank")?;
            if rank > MAX_RANK {
                return Err(bad(&at, format!("rank {rank}; at most {MAX_RANK}")));
            }
            let raw_dtype = c.u8("a field type")?;
            let dtype = DType::from_u8(raw_dtype)
                .ok_or_else(|| bad(&at, format!("unknown element type {raw_dtype}")))?;
            let offset = c.u64("a field offset")?;
            let mut shape = Vec::with_capacity(rank as usize);
            let mut bytes = dtype.size();
            for _ in 0..rank {
                let extent = c.u64("a field extent")?;
                bytes = bytes
                    .checked_mul(extent)
                    .ok_or_else(|| bad(&at, "the shape overflows"))?;
                shape.push(extent);
            }
            let end = offset
                .checked_add(bytes)
                .ok_or_else(|| bad(&at, "the offset overflows"))?;
            if end > data.len() as u64 {
                return Err(bad(
                    &at,
                    format!(
                        "data at bytes {offset}..{end} runs past the end of the file ({} bytes)",
                        data.len()
                    ),
                ));
            }
            fields.push(Field {
                name,
                dtype,
                shape,
                offset,
                bytes,
            });
        }
        Ok(TensorFile { fields, data })
    }

    pub fn field(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }

    fn require(&self, name: &str) -> Result<&Field> {
        self.field(name).ok_or_else(|| {
            bad(
                format!("field {name:?}"),
                "missing (an RGB RGL file has theta_i, phi_i, ndf, sigma, vndf, luminance, rgb)",
            )
        })
    }

    /// A float32 field of the given rank, as f32 values; every value must be finite.
    fn f32s(&self, name: &str, rank: usize) -> Result<(Vec<f32>, Vec<usize>)> {
        let f = self.require(name)?;
        let at = format!("field {name:?}");
        if f.dtype != DType::F32 {
            return Err(bad(
                &at,
                format!("element type {:?}; expected float32", f.dtype),
            ));
        }
        if f.shape.len() != rank {
            return Err(bad(&at, format!("rank {}; expected {rank}", f.shape.len())));
        }
        let bytes = &self.data[f.offset as usize..(f.offset + f.bytes) as usize];
        let values: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(bad(&at, format!("value {k} is {}", values[k])));
        }
        let shape = f.shape.iter().map(|&e| e as usize).collect();
        Ok((values, shape))
    }

    /// The `description` text, when present.
    pub fn description(&self) -> Option<String> {
        let f = self.field("description")?;
        (f.dtype == DType::U8).then(|| {
            String::from_utf8_lossy(&self.data[f.offset as usize..(f.offset + f.bytes) as usize])
                .trim_end_matches('\0')
                .to_string()
        })
    }
}

/// A bilinear density on [0, 1]² tabulated at `size` = (nx, ny) points, optionally over
/// parameters (each tabulated at given values, linearly interpolated), with the
/// marginal–conditional CDFs that invert it when `invertible`.
#[derive(Debug, Clone)]
pub(super) struct Warp {
    nx: usize,
    ny: usize,
    param_values: Vec<Vec<f32>>,
    /// Stride of each parameter in slices (0 for a parameter with one value).
    param_strides: Vec<usize>,
    data: Vec<f32>,
    marginal_cdf: Vec<f32>,
    conditional_cdf: Vec<f32>,
}

/// Interpolation weights and base slice of a parameter vector. Only the parameters that
/// fall strictly between two tabulated values interpolate; an exact hit (t = 0 or 1) is
/// folded into `slice`, so a lookup visits 2^`active` corners, never a zero-weight one.
struct ParamWeights {
    /// (stride in slices, t) of each interpolating parameter, in parameter order.
    active: [(usize, f32); 3],
    count: usize,
    slice: usize,
}

impl Warp {
    /// `data` is C-ordered [P0, P1, …, ny, nx].
    pub(super) fn new(
        nx: usize,
        ny: usize,
        data: Vec<f32>,
        param_values: Vec<Vec<f32>>,
        invertible: bool,
        at: &str,
    ) -> Result<Warp> {
        if nx < 2 || ny < 2 {
            return Err(bad(at, format!("a {nx}×{ny} grid; at least 2×2 is needed")));
        }
        let mut slices = 1usize;
        let mut param_strides = vec![0; param_values.len()];
        for (d, values) in param_values.iter().enumerate().rev() {
            if values.is_empty() {
                return Err(bad(at, "a parameter with no values"));
            }
            if values
                .windows(2)
                .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
            {
                return Err(bad(at, format!("parameter {d} values are not increasing")));
            }
            param_strides[d] = if values.len() > 1 { slices } else { 0 };
            slices *= values.len();
        }
        let n = nx * ny;
        if data.len() != slices * n {
            return Err(bad(
                at,
                format!("{} values; the shape needs {}", data.len(), slices * n),
            ));
        }
        let mut warp = Warp {
            nx,
            ny,
            param_values,
            param_strides,
            data,
            marginal_cdf: Vec::new(),
            conditional_cdf: Vec::new(),
        };
        if invertible {
            warp.build_cdfs(slices, at)?;
        }
        Ok(warp)
    }

    /// Per slice: row CDFs by the trapezoid rule, the marginal CDF over rows, both
    /// normalised, and the density divided by the slice's integral.
    fn build_cdfs(&mut self, slices: usize, at: &str) -> Result<()> {
        let (nx, ny) = (self.nx, self.ny);
        let n = nx * ny;
        self.marginal_cdf = vec![0.0; slices * ny];
        self.conditional_cdf = vec![0.0; slices * n];
        for slice in 0..slices {
            let data = &mut self.data[slice * n..(slice + 1) * n];
            let cond = &mut self.conditional_cdf[slice * n..(slice + 1) * n];
            let marg = &mut self.marginal_cdf[slice * ny..(slice + 1) * ny];
            for y in 0..ny {
                let mut sum = 0.0f64;
                cond[y * nx] = 0.0;
                for x in 0..nx - 1 {
                    let i = y * nx + x;
                    sum += 0.5 * (data[i] as f64 + data[i + 1] as f64);
                    cond[i + 1] = sum as f32;
                }
            }
            let mut sum = 0.0f64;
            marg[0] = 0.0;
            for y in 0..ny - 1 {
                sum += 0.5 * (cond[(y + 1) * nx - 1] as f64 + cond[(y + 2) * nx - 1] as f64);
                marg[y + 1] = sum as f32;
            }
            let total = marg[ny - 1];
            if !(total > 0.0 && total.is_finite()) {
                return Err(bad(
                    at,
                    format!("slice {slice} has no positive density to invert"),
                ));
            }
            let k = 1.0 / total;
            cond.iter_mut().for_each(|v| *v *= k);
            marg.iter_mut().for_each(|v| *v *= k);
            data.iter_mut().for_each(|v| *v *= k);
        }
        Ok(())
    }

    fn weights(&self, params: &[f32]) -> ParamWeights {
        let mut pw = ParamWeights {
            active: [(0, 0.0); 3],
            count: 0,
            slice: 0,
        };
        for (d, values) in self.param_values.iter().enumerate() {
            if values.len() == 1 {
                continue;
            }
            let p = params[d];
            // The last index i ≤ len − 2 with values[i] ≤ p (0 when none is); the values
            // are strictly increasing (checked in `new`).
            let i = values[1..values.len() - 1].partition_point(|v| *v <= p);
            let (p0, p1) = (values[i], values[i + 1]);
            let t = ((p - p0) / (p1 - p0)).clamp(0.0, 1.0);
            let stride = self.param_strides[d];
            if t == 0.0 {
                pw.slice += stride * i;
            } else if t == 1.0 {
                pw.slice += stride * (i + 1);
            } else {
                pw.slice += stride * i;
                pw.active[pw.count] = (stride, t);
                pw.count += 1;
            }
        }
        pw
    }

    /// `table[base + index]` interpolated over the parameter corners; `slice_len` is the
    /// table's length per slice.
    fn lookup(&self, table: &[f32], index: usize, slice_len: usize, pw: &ParamWeights) -> f32 {
        let mut sum = 0.0f32;
        for corner in 0..(1usize << pw.count) {
            let mut weight = 1.0f32;
            let mut slice = pw.slice;
            for (d, &(stride, t)) in pw.active[..pw.count].iter().enumerate() {
                if (corner >> d) & 1 == 1 {
                    weight *= t;
                    slice += stride;
                } else {
                    weight *= 1.0 - t;
                }
            }
            sum += weight * table[slice * slice_len + index];
        }
        sum
    }

    /// The bilinear interpolant at `pos` ∈ [0, 1]² (for the raw, unnormalised warps).
    fn eval(&self, pos: [f32; 2], params: &[f32]) -> f32 {
        let pw = self.weights(params);
        let (fx, fy) = (pos[0] * (self.nx - 1) as f32, pos[1] * (self.ny - 1) as f32);
        let (ix, iy) = (
            (fx.max(0.0) as usize).min(self.nx - 2),
            (fy.max(0.0) as usize).min(self.ny - 2),
        );
        let (wx, wy) = (fx - ix as f32, fy - iy as f32);
        let n = self.nx * self.ny;
        let i = iy * self.nx + ix;
        let v00 = self.lookup(&self.data, i, n, &pw);
        let v10 = self.lookup(&self.data, i + 1, n, &pw);
        let v01 = self.lookup(&self.data, i + self.nx, n, &pw);
        let v11 = self.lookup(&self.data, i + self.nx + 1, n, &pw);
        (1.0 - wy) * ((1.0 - wx) * v00 + wx * v10) + wy * ((1.0 - wx) * v01 + wx * v11)
    }

    /// The inverse of the marginal–conditional warp: the uniform sample that maps to
    /// `pos` (the x coordinate through the conditional CDF of the bilinear rows, y through
    /// the marginal).
    pub(super) fn invert(&self, pos: [f32; 2], params: &[f32]) -> [f32; 2] {
        let pw = self.weights(params);
        let (nx, ny) = (self.nx, self.ny);
        let n = nx * ny;
        let (fx, fy) = (pos[0] * (nx - 1) as f32, pos[1] * (ny - 1) as f32);
        let (ix, iy) = (
            (fx.max(0.0) as usize).min(nx - 2),
            (fy.max(0.0) as usize).min(ny - 2),
        );
        let (mut sx, mut sy) = (fx - ix as f32, fy - iy as f32);
        let i = iy * nx + ix;
        let v00 = self.lookup(&self.data, i, n, &pw);
        let v10 = self.lookup(&self.data, i + 1, n, &pw);
        let v01 = self.lookup(&self.data, i + nx, n, &pw);
        let v11 = self.lookup(&self.data, i + nx + 1, n, &pw);
        let c0 = (1.0 - sy) * v00 + sy * v01;
        let c1 = (1.0 - sy) * v10 + sy * v11;
        // ∫₀^sx of the linear column density, plus the CDF up to this cell, over the row total.
        sx *= c0 + 0.5 * sx * (c1 - c0);
        let k0 = self.lookup(&self.conditional_cdf, i, n, &pw);
        let k1 = self.lookup(&self.conditional_cdf, i + nx, n, &pw);
        sx += (1.0 - sy) * k0 + sy * k1;
        let row = iy * nx;
        let r0 = self.lookup(&self.conditional_cdf, row + nx - 1, n, &pw);
        let r1 = self.lookup(&self.conditional_cdf, row + 2 * nx - 1, n, &pw);
        sx /= (1.0 - sy) * r0 + sy * r1;
        sy *= r0 + 0.5 * sy * (r1 - r0);
        sy += self.lookup(&self.marginal_cdf, iy, ny, &pw);
        [sx, sy]
    }
}

/// An isotropic RGB RGL BRDF.
#[derive(Debug, Clone)]
pub struct RglBrdf {
    ndf: Warp,
    sigma: Warp,
    vndf: Warp,
    rgb: Warp,
    /// The `jacobian` flag: whether the tabulated values are divided by the warp's
    /// Jacobian ndf/(4·sigma) (every RGL database file is).
    jacobian: bool,
    pub description: Option<String>,
}

pub(super) fn theta_to_u(theta: f32) -> f32 {
    (theta * (2.0 / std::f32::consts::PI)).sqrt()
}

fn phi_to_u(phi: f32) -> f32 {
    (phi + std::f32::consts::PI) / (2.0 * std::f32::consts::PI)
}

impl RglBrdf {
    /// Reads an RGB isotropic file; spectral and anisotropic files are refused by name.
    pub fn parse(bytes: &[u8]) -> Result<RglBrdf> {
        let tf = TensorFile::parse(bytes)?;
        let unsupported = |message: String| BrdfError::Unsupported {
            format: FORMAT,
            message,
        };
        if tf.field("rgb").is_none() {
            if tf.field("spectra").is_some() || tf.field("wavelengths").is_some() {
                return Err(unsupported(
                    "this is a spectral RGL file (fields `spectra`, `wavelengths`); only the RGB variant (`*_rgb.bsdf`, field `rgb`) is supported".into(),
                ));
            }
            return Err(bad("field \"rgb\"", "missing"));
        }
        let (theta_i, t_shape) = tf.f32s("theta_i", 1)?;
        let (phi_i, p_shape) = tf.f32s("phi_i", 1)?;
        if p_shape[0] > 2 {
            return Err(unsupported(format!(
                "this RGL file is anisotropic (phi_i has {} values); only isotropic files are supported",
                p_shape[0]
            )));
        }
        let (n_phi, n_theta) = (p_shape[0], t_shape[0]);
        let two_d = |name: &str| -> Result<Warp> {
            let (data, shape) = tf.f32s(name, 2)?;
            Warp::new(
                shape[1],
                shape[0],
                data,
                Vec::new(),
                false,
                &format!("field {name:?}"),
            )
        };
        let ndf = two_d("ndf")?;
        let sigma = two_d("sigma")?;
        let (vndf_data, vs) = tf.f32s("vndf", 4)?;
        if vs[0] != n_phi || vs[1] != n_theta {
            return Err(bad(
                "field \"vndf\"",
                format!("shape {vs:?} does not start with [phi_i, theta_i] = [{n_phi}, {n_theta}]"),
            ));
        }
        let vndf = Warp::new(
            vs[3],
            vs[2],
            vndf_data,
            vec![phi_i.clone(), theta_i.clone()],
            true,
            "field \"vndf\"",
        )?;
        let (rgb_data, rs) = tf.f32s("rgb", 5)?;
        if rs[0] != n_phi || rs[1] != n_theta || rs[2] != 3 {
            return Err(bad(
                "field \"rgb\"",
                format!("shape {rs:?}; expected [{n_phi}, {n_theta}, 3, n, n]"),
            ));
        }
        let rgb = Warp::new(
            rs[4],
            rs[3],
            rgb_data,
            vec![phi_i, theta_i, vec![0.0, 1.0, 2.0]],
            false,
            "field \"rgb\"",
        )?;
        let jacobian = match tf.field("jacobian") {
            None => true,
            Some(f) if f.dtype == DType::U8 && f.bytes >= 1 => tf.data[f.offset as usize] != 0,
            Some(f) => {
                return Err(bad(
                    "field \"jacobian\"",
                    format!(
                        "element type {:?} with {} bytes; expected one uint8",
                        f.dtype, f.bytes
                    ),
                ));
            }
        };
        Ok(RglBrdf {
            ndf,
            sigma,
            vndf,
            rgb,
            jacobian,
            description: tf.description(),
        })
    }

    /// fr(ωi, ωo) in sr⁻¹ per RGB channel: the reference value S over cos θ_o
    /// (0 where either direction is at or below the horizon).
    pub fn eval(&self, dir_in: Vec3, dir_out: Vec3) -> [f64; 3] {
        if dir_out.z <= 0.0 {
            return [0.0; 3];
        }
        self.eval_cosine(dir_in, dir_out).map(|s| s / dir_out.z)
    }

    /// S(ωi, ωo) = fr(ωi, ωo)·cos θ_o per RGB channel, exactly as `powitacq_rgb` and
    /// Mitsuba 3's `measured` plugin evaluate it (in f32), with ωi the direction the
    /// file tabulates (θ_i, φ_i).
    pub fn eval_cosine(&self, dir_in: Vec3, dir_out: Vec3) -> [f64; 3] {
        if dir_in.z <= 0.0 || dir_out.z <= 0.0 {
            return [0.0; 3];
        }
        let wi = [dir_in.x as f32, dir_in.y as f32, dir_in.z as f32];
        let wo = [dir_out.x as f32, dir_out.y as f32, dir_out.z as f32];
        let sum = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
        let len = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
        let wm = [sum[0] / len, sum[1] / len, sum[2] / len];
        let theta_i = wi[2].clamp(-1.0, 1.0).acos();
        let phi_i = wi[1].atan2(wi[0]);
        let theta_m = wm[2].clamp(-1.0, 1.0).acos();
        let phi_m = wm[1].atan2(wm[0]);
        let u_wi = [theta_to_u(theta_i), phi_to_u(phi_i)];
        // Isotropic files tabulate the half vector's azimuth relative to φ_i.
        let mut u_wm = [theta_to_u(theta_m), phi_to_u(phi_m - phi_i)];
        u_wm[1] -= u_wm[1].floor();
        let params = [phi_i, theta_i];
        let sample = self.vndf.invert(u_wm, &params);
        let scale = if self.jacobian {
            self.ndf.eval(u_wm, &[]) / (4.0 * self.sigma.eval(u_wi, &[]))
        } else {
            1.0
        };
        std::array::from_fn(|c| {
            let v = self.rgb.eval(sample, &[phi_i, theta_i, c as f32]).max(0.0) * scale;
            if v.is_finite() { v as f64 } else { 0.0 }
        })
    }
}
