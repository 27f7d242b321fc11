//! The building blocks of the run file: H5MD time-dependent elements, attributes and text.

use std::str::FromStr;

use hdf5::types::VarLenUnicode;
use hdf5::{Dataset, Group, H5Type};
use ndarray::{ArrayView1, ArrayView2, s};

use crate::schema::h5;

pub(crate) fn vstr(s: &str) -> VarLenUnicode {
    VarLenUnicode::from_str(s).unwrap_or_else(|_| VarLenUnicode::from_str("?").expect("ascii"))
}

pub(crate) fn attr_str(g: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    if g.attr(name).is_ok() {
        g.delete_attr(name)?;
    }
    g.new_attr::<VarLenUnicode>()
        .shape(())
        .create(name)?
        .write_scalar(&vstr(value))
}

pub(crate) fn attr_f64(g: &hdf5::Location, name: &str, value: f64) -> hdf5::Result<()> {
    if g.attr(name).is_ok() {
        g.delete_attr(name)?;
    }
    g.new_attr::<f64>().create(name)?.write_scalar(&value)
}

pub(crate) fn attr_i64(g: &hdf5::Location, name: &str, value: i64) -> hdf5::Result<()> {
    if g.attr(name).is_ok() {
        g.delete_attr(name)?;
    }
    g.new_attr::<i64>().create(name)?.write_scalar(&value)
}

/// A scalar text dataset (for long text: attributes are meant to be small).
pub(crate) fn text_dataset(g: &Group, name: &str, value: &str) -> hdf5::Result<()> {
    if g.link_exists(name) {
        g.unlink(name)?;
    }
    g.new_dataset::<VarLenUnicode>()
        .shape(())
        .create(name)?
        .write_scalar(&vstr(value))
}

/// Reads a scalar text dataset.
pub fn read_text(g: &Group, name: &str) -> hdf5::Result<String> {
    let v: VarLenUnicode = g.dataset(name)?.read_scalar()?;
    Ok(v.as_str().to_string())
}

/// An H5MD time-dependent element: `step`, `time` and `value` growing along the first axis.
#[derive(Debug)]
pub struct Element {
    step: Dataset,
    time: Dataset,
    value: Dataset,
    tail: Vec<usize>,
}

impl Element {
    /// Creates the element `name` in `group` with rows of shape `tail`.
    pub fn create<T: H5Type>(group: &Group, name: &str, tail: &[usize]) -> hdf5::Result<Self> {
        let g = group.create_group(name)?;
        let rows = if tail.iter().product::<usize>() > 4096 {
            1
        } else {
            64
        };
        let step = g.new_dataset::<i64>().chunk(64).shape(0..).create(h5::STEP)?;
        let time = g.new_dataset::<f64>().chunk(64).shape(0..).create(h5::TIME)?;
        let value = match tail.len() {
            0 => g
                .new_dataset::<T>()
                .chunk(rows)
                .shape(0..)
                .create(h5::VALUE)?,
            1 => g
                .new_dataset::<T>()
                .chunk((rows, tail[0].max(1)))
                .shape((0.., tail[0]))
                .create(h5::VALUE)?,
            2 => g
                .new_dataset::<T>()
                .chunk((rows, tail[0].max(1), tail[1].max(1)))
                .shape((0.., tail[0], tail[1]))
                .create(h5::VALUE)?,
            _ => unreachable!("elements have at most 2 trailing dimensions"),
        };
        Ok(Element {
            step,
            time,
            value,
            tail: tail.to_vec(),
        })
    }

    /// Opens an existing element.
    pub fn open(group: &Group, name: &str) -> hdf5::Result<Self> {
        let g = group.group(name)?;
        let value = g.dataset(h5::VALUE)?;
        let tail = value.shape()[1..].to_vec();
        Ok(Element {
            step: g.dataset(h5::STEP)?,
            time: g.dataset(h5::TIME)?,
            value,
            tail,
        })
    }

    /// Rows written.
    pub fn len(&self) -> usize {
        self.step.shape()[0]
    }

    /// Writes row `k` (the current length or below, overwriting), `data` flattened row-major.
    pub fn write<T: H5Type>(&self, k: usize, step: u64, time: f64, data: &[T]) -> hdf5::Result<()> {
        let n = (k + 1).max(self.len());
        let mut shape = vec![n];
        shape.extend(&self.tail);
        self.value.resize(shape)?;
        match self.tail.len() {
            0 => self.value.write_slice(&data[..1], s![k..k + 1])?,
            1 => {
                let v = ArrayView1::from_shape(self.tail[0], data).map_err(|e| e.to_string())?;
                self.value.write_slice(v, s![k, ..])?
            }
            _ => {
                let v = ArrayView2::from_shape((self.tail[0], self.tail[1]), data)
                    .map_err(|e| e.to_string())?;
                self.value.write_slice(v, s![k, .., ..])?
            }
        }
        self.step.resize(n)?;
        self.step.write_slice(&[step as i64], s![k..k + 1])?;
        self.time.resize(n)?;
        self.time.write_slice(&[time], s![k..k + 1])?;
        Ok(())
    }

    /// Drops the rows from `rows` on.
    pub fn truncate(&self, rows: usize) -> hdf5::Result<()> {
        if rows >= self.len() {
            return Ok(());
        }
        let mut shape = vec![rows];
        shape.extend(&self.tail);
        self.value.resize(shape)?;
        self.step.resize(rows)?;
        self.time.resize(rows)
    }

    /// The shape of one row.
    pub fn tail(&self) -> &[usize] {
        &self.tail
    }

    /// The `value` dataset.
    pub fn value(&self) -> &Dataset {
        &self.value
    }
}

