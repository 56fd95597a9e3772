//! Encoders: the checked types to payload bytes (spec section 7), each
//! refusing what the spec does not allow (counts past `u32`, non-finite
//! values) before it writes.

use super::*;

fn count_u32(what: &str, n: usize) -> Result<u32, FormatError> {
    u32::try_from(n).map_err(|_| unwritable(what, format!("{n} items exceed 2^32 - 1")))
}

fn put_f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

impl Mesh {
    pub fn encode(&self) -> Result<Vec<u8>, FormatError> {
        let v = self.positions.len();
        let nv = count_u32("mesh vertices", v)?;
        let nt = count_u32("mesh triangles", self.triangles.len())?;
        if self.normals.len() != v {
            return Err(unwritable(
                "mesh",
                format!("{} normals for {v} vertices", self.normals.len()),
            ));
        }
        if let Some(c) = &self.colours {
            if c.len() != v {
                return Err(unwritable(
                    "mesh",
                    format!("{} colours for {v} vertices", c.len()),
                ));
            }
        }
        if self.tiles.len() != self.triangles.len() {
            return Err(unwritable(
                "mesh",
                format!("{} tile addresses for {nt} triangles", self.tiles.len()),
            ));
        }
        if let Some(t) = self
            .triangles
            .iter()
            .position(|t| t.iter().any(|&i| i >= nv))
        {
            return Err(unwritable(
                "mesh",
                format!("triangle {t} indexes past {nv} vertices"),
            ));
        }
        let flags = if self.colours.is_some() {
            MESH_FLAG_COLOURS
        } else {
            0
        };
        let mut out = Vec::with_capacity(MESH_HEADER_SIZE + v * 28 + self.triangles.len() * 20);
        out.extend_from_slice(&nv.to_le_bytes());
        out.extend_from_slice(&nt.to_le_bytes());
        out.extend_from_slice(&flags.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        put_f32s(&mut out, self.positions.as_flattened());
        put_f32s(&mut out, self.normals.as_flattened());
        if let Some(c) = &self.colours {
            out.extend_from_slice(c.as_flattened());
        }
        for t in &self.triangles {
            for i in t {
                out.extend_from_slice(&i.to_le_bytes());
            }
        }
        for a in &self.tiles {
            out.extend_from_slice(&a.page.to_le_bytes());
            out.extend_from_slice(&a.slot.to_le_bytes());
        }
        Ok(out)
    }
}

impl TilePage {
    pub fn encode(&self) -> Result<Vec<u8>, FormatError> {
        let r = usize::from(self.resolution);
        if r == 0 {
            return Err(unwritable("tile page", "resolution 0"));
        }
        if !self.texels.len().is_multiple_of(r * r) {
            return Err(unwritable(
                "tile page",
                format!(
                    "{} texels is not a whole number of {r}x{r} tiles",
                    self.texels.len()
                ),
            ));
        }
        let count = count_u32("tiles", self.tile_count())?;
        let mut out = Vec::with_capacity(TILE_HEADER_SIZE + self.texels.len() * 4);
        out.extend_from_slice(&self.page.to_le_bytes());
        out.extend_from_slice(&self.resolution.to_le_bytes());
        out.extend_from_slice(&TEXEL_OCT16.to_le_bytes());
        out.extend_from_slice(&count.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        for q in &self.texels {
            out.extend_from_slice(&q[0].to_le_bytes());
            out.extend_from_slice(&q[1].to_le_bytes());
        }
        Ok(out)
    }
}

fn encode_grid_body(out: &mut Vec<u8>, d: &GridData, n: u64) -> Result<(), FormatError> {
    let n = usize::try_from(n).map_err(|_| unwritable("grid", "vertex count exceeds memory"))?;
    if d.valid.len() != n {
        return Err(unwritable(
            "grid",
            format!("{} validity flags for {n} vertices", d.valid.len()),
        ));
    }
    if d.full.is_none() && d.compact.is_none() {
        return Err(unwritable("grid", "neither full nor compact vectors"));
    }
    let mut bits = vec![0u8; n.div_ceil(8)];
    for (i, _) in d.valid.iter().enumerate().filter(|(_, v)| **v) {
        bits[i / 8] |= 1 << (i % 8);
    }
    out.extend_from_slice(&bits);
    if let Some((precision, v)) = &d.full {
        if v.len() != n * FULL_SCALARS_PER_VERTEX {
            return Err(unwritable(
                "grid",
                format!("{} full scalars for {n} vertices", v.len()),
            ));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(unwritable("grid", "non-finite irradiance"));
        }
        match precision {
            Precision::F16 => {
                for x in v {
                    out.extend_from_slice(&f16::from_f32(*x).to_le_bytes());
                }
            }
            Precision::F32 => put_f32s(out, v),
        }
    }
    if let Some(c) = &d.compact {
        if c.len() != n * 6 {
            return Err(unwritable(
                "grid",
                format!("{} compact vectors for {n} vertices", c.len()),
            ));
        }
        for cv in c {
            for x in cv.colour {
                out.extend_from_slice(&f16::from_f32(x).to_le_bytes());
            }
            out.extend_from_slice(&cv.direction[0].to_le_bytes());
            out.extend_from_slice(&cv.direction[1].to_le_bytes());
        }
    }
    Ok(())
}

impl IrradianceGrid3 {
    /// `nx ny nz`, saturating at `u64::MAX` (which no payload can hold).
    pub fn vertex_count(&self) -> u64 {
        self.dims
            .iter()
            .fold(1u64, |a, &d| a.saturating_mul(u64::from(d)))
    }

    pub fn encode(&self) -> Result<Vec<u8>, FormatError> {
        let n = self.vertex_count();
        let mut out = Vec::new();
        out.extend_from_slice(&self.id.to_le_bytes());
        for d in self.dims {
            out.extend_from_slice(&d.to_le_bytes());
        }
        out.extend_from_slice(&self.data.forms().to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        put_f32s(&mut out, &self.origin);
        put_f32s(&mut out, &self.spacing);
        encode_grid_body(&mut out, &self.data, n)?;
        Ok(out)
    }
}

impl IrradianceGrid2 {
    pub fn vertex_count(&self) -> u64 {
        u64::from(self.dims[0]) * u64::from(self.dims[1])
    }

    pub fn encode(&self) -> Result<Vec<u8>, FormatError> {
        let mut out = Vec::new();
        out.extend_from_slice(&self.id.to_le_bytes());
        out.extend_from_slice(&self.dims[0].to_le_bytes());
        out.extend_from_slice(&self.dims[1].to_le_bytes());
        out.extend_from_slice(&self.data.forms().to_le_bytes());
        for v in [self.origin, self.axis_u, self.axis_v, self.normal] {
            put_f32s(&mut out, &v);
        }
        put_f32s(&mut out, &self.spacing);
        encode_grid_body(&mut out, &self.data, self.vertex_count())?;
        Ok(out)
    }
}
