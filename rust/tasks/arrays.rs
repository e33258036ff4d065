//! The MjData fields of N simulations as the hooks read them (see the parent module's
//! "Arrays"), and the widths a task needs of each.

use crate::error::{Error, Result};

/// Rows of one field over N simulations: row `i` is `data[i * stride ..][..width]`.
#[derive(Debug, Clone, Copy)]
pub struct Rows<'a> {
    data: &'a [f64],
    pub(super) n: usize,
    stride: usize,
    pub(super) width: usize,
}

fn check_rows(what: &str, len: usize, n: usize, stride: usize, width: usize) -> Result<()> {
    let span = if n == 0 { 0 } else { (n - 1) * stride + width };
    if (n > 1 && stride < width) || len < span {
        return Err(Error::shape(
            what,
            format!("{n} rows of {width} values, {stride} apart"),
            format!("{len} values"),
        ));
    }
    Ok(())
}

impl<'a> Rows<'a> {
    /// `n` rows of `width` values, `stride` apart, in `data`.
    pub fn new(what: &str, data: &'a [f64], n: usize, stride: usize, width: usize) -> Result<Self> {
        check_rows(what, data.len(), n, stride, width)?;
        Ok(Rows {
            data,
            n,
            stride,
            width,
        })
    }

    /// All of `data` as one row.
    pub fn single(data: &'a [f64]) -> Self {
        Rows {
            data,
            n: 1,
            stride: data.len(),
            width: data.len(),
        }
    }

    pub(super) fn row(&self, i: usize) -> &'a [f64] {
        &self.data[i * self.stride..][..self.width]
    }
}

/// Mutable rows (the record vectors, `eq_active`).
#[derive(Debug)]
pub struct RowsMut<'a> {
    data: &'a mut [f64],
    pub(super) n: usize,
    stride: usize,
    pub(super) width: usize,
}

impl<'a> RowsMut<'a> {
    /// `n` rows of `width` values, `stride` apart, in `data`.
    pub fn new(
        what: &str,
        data: &'a mut [f64],
        n: usize,
        stride: usize,
        width: usize,
    ) -> Result<Self> {
        check_rows(what, data.len(), n, stride, width)?;
        Ok(RowsMut {
            data,
            n,
            stride,
            width,
        })
    }

    /// All of `data` as one row.
    pub fn single(data: &'a mut [f64]) -> Self {
        let len = data.len();
        RowsMut {
            data,
            n: 1,
            stride: len,
            width: len,
        }
    }

    pub(super) fn row(&mut self, i: usize) -> &mut [f64] {
        &mut self.data[i * self.stride..][..self.width]
    }
}

/// The MjData fields the hooks read, over N simulations.
#[derive(Debug, Clone, Copy)]
pub struct Sim<'a> {
    pub qpos: Rows<'a>,
    pub qvel: Rows<'a>,
    pub xpos: Rows<'a>,
    pub xmat: Rows<'a>,
    pub site_xpos: Rows<'a>,
    pub geom_xpos: Rows<'a>,
    pub geom_xmat: Rows<'a>,
    pub sensordata: Rows<'a>,
    pub cam_xpos: Rows<'a>,
    pub cam_xmat: Rows<'a>,
}

/// One simulation's fields (see the module docs for the indexing).
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    pub qpos: &'a [f64],
    pub qvel: &'a [f64],
    pub(super) xpos: &'a [f64],
    pub(super) xmat: &'a [f64],
    pub(super) site_xpos: &'a [f64],
    pub(super) geom_xpos: &'a [f64],
    pub(super) geom_xmat: &'a [f64],
    pub sensordata: &'a [f64],
    pub(super) cam_xpos: &'a [f64],
    pub(super) cam_xmat: &'a [f64],
}

fn vec3(a: &[f64], id: usize) -> [f64; 3] {
    [a[3 * id], a[3 * id + 1], a[3 * id + 2]]
}

fn mat9(a: &[f64], id: usize) -> [f64; 9] {
    let mut m = [0.0; 9];
    m.copy_from_slice(&a[9 * id..9 * id + 9]);
    m
}

impl Row<'_> {
    /// A body's position.
    pub fn body(&self, id: usize) -> [f64; 3] {
        vec3(self.xpos, id)
    }
    /// A body's rotation matrix.
    pub fn body_mat(&self, id: usize) -> [f64; 9] {
        mat9(self.xmat, id)
    }
    /// A site's position.
    pub fn site(&self, id: usize) -> [f64; 3] {
        vec3(self.site_xpos, id)
    }
    /// A geom's position.
    pub fn geom(&self, id: usize) -> [f64; 3] {
        vec3(self.geom_xpos, id)
    }
    /// A geom's rotation matrix.
    pub fn geom_mat(&self, id: usize) -> [f64; 9] {
        mat9(self.geom_xmat, id)
    }
    /// A camera's position and rotation matrix (its columns: the camera's axes in the world).
    pub fn camera(&self, id: usize) -> ([f64; 3], [f64; 9]) {
        (vec3(self.cam_xpos, id), mat9(self.cam_xmat, id))
    }
}

/// The minimum width of each field a task reads (one past its largest index).
#[derive(Debug, Clone, Copy, Default)]
pub struct Needs {
    pub qpos: usize,
    pub qvel: usize,
    pub xpos: usize,
    pub xmat: usize,
    pub site_xpos: usize,
    pub geom_xpos: usize,
    pub geom_xmat: usize,
    pub sensordata: usize,
    pub cam_xpos: usize,
    pub cam_xmat: usize,
    pub eq_active: usize,
}

fn grow(field: &mut usize, end: usize) {
    *field = (*field).max(end);
}

impl Needs {
    pub fn body(&mut self, id: usize) {
        grow(&mut self.xpos, 3 * id + 3);
    }
    pub fn body_mat(&mut self, id: usize) {
        grow(&mut self.xmat, 9 * id + 9);
    }
    pub fn site(&mut self, id: usize) {
        grow(&mut self.site_xpos, 3 * id + 3);
    }
    pub fn geom(&mut self, id: usize) {
        grow(&mut self.geom_xpos, 3 * id + 3);
        grow(&mut self.geom_xmat, 9 * id + 9);
    }
    pub fn qpos(&mut self, adr: usize, len: usize) {
        grow(&mut self.qpos, adr + len);
    }
    pub fn qvel(&mut self, adr: usize, len: usize) {
        grow(&mut self.qvel, adr + len);
    }
    pub fn sensor(&mut self, adr: usize, len: usize) {
        grow(&mut self.sensordata, adr + len);
    }
    pub fn camera(&mut self, id: usize) {
        grow(&mut self.cam_xpos, 3 * id + 3);
        grow(&mut self.cam_xmat, 9 * id + 9);
    }
    pub fn eq(&mut self, id: usize) {
        grow(&mut self.eq_active, id + 1);
    }
}
