//! The contact network of every snapshot, as one flat table ([`crate::schema`]'s
//! `/contacts`): one dataset per field of [`CONTACT_FIELDS`], the rows of all snapshots one
//! after the other, and an H5MD element `count` with the number of rows of each snapshot (so
//! snapshot k holds the rows from the sum of the counts before k). The count is written
//! last: its length is the number of complete snapshots.

use hdf5::{Dataset, Group};
use ndarray::{ArrayView2, s};
use spherocyl_core::contact::{CONTACT_FIELDS, ContactColumn, contact_columns};
use spherocyl_core::Simulation;

use super::element::{Element, attr_str};
use crate::schema::h5;

/// Rows per chunk of the flat datasets.
const CHUNK_ROWS: usize = 1024;

/// The writer's handle on the contact table of a run file.
#[derive(Debug)]
pub(crate) struct ContactTable {
    count: Element,
    columns: Vec<Dataset>,
    /// Rows of the complete snapshots.
    rows: usize,
}

impl ContactTable {
    /// Creates the table in `file`.
    pub fn create(file: &hdf5::File) -> hdf5::Result<ContactTable> {
        let g = file.create_group(h5::CONTACTS)?;
        attr_str(
            &g,
            "layout",
            "the rows of every snapshot one after the other: snapshot k holds the count[k] rows \
             from the sum of the counts before it",
        )?;
        let count = Element::create::<i64>(&g, h5::CONTACT_COUNT, &[])?;
        let mut columns = Vec::new();
        // The kind of each column, as the core's columns of no contact say.
        for (q, kind) in CONTACT_FIELDS.iter().zip(contact_columns(&[], &[])) {
            let d = match kind {
                ContactColumn::Index(_) => g.new_dataset::<u32>().chunk(CHUNK_ROWS).shape(0..).create(q.name)?,
                ContactColumn::Flag(_) => g.new_dataset::<u8>().chunk(CHUNK_ROWS).shape(0..).create(q.name)?,
                ContactColumn::Vector(_) => g
                    .new_dataset::<f64>()
                    .chunk((CHUNK_ROWS, 3))
                    .shape((0.., 3))
                    .create(q.name)?,
                ContactColumn::Real(_) => g.new_dataset::<f64>().chunk(CHUNK_ROWS).shape(0..).create(q.name)?,
            };
            attr_str(&d, "unit", q.unit)?;
            attr_str(&d, "meaning", q.meaning)?;
            columns.push(d);
        }
        Ok(ContactTable { count, columns, rows: 0 })
    }

    /// Opens the table of `file`, `None` in files of earlier versions (which have none).
    pub fn open(file: &hdf5::File) -> hdf5::Result<Option<ContactTable>> {
        if !file.link_exists(h5::CONTACTS) {
            return Ok(None);
        }
        let g: Group = file.group(h5::CONTACTS)?;
        let count = Element::open(&g, h5::CONTACT_COUNT)?;
        let columns = CONTACT_FIELDS
            .iter()
            .map(|q| g.dataset(q.name))
            .collect::<hdf5::Result<Vec<_>>>()?;
        let mut t = ContactTable { count, columns, rows: 0 };
        t.rows = t.rows_of(t.count.len())?;
        Ok(Some(t))
    }

    /// Snapshots held.
    pub fn len(&self) -> usize {
        self.count.len()
    }

    fn rows_of(&self, snapshots: usize) -> hdf5::Result<usize> {
        let counts: Vec<i64> = self.count.value().read_slice_1d(s![..snapshots])?.to_vec();
        counts
            .iter()
            .try_fold(0usize, |a, &c| usize::try_from(c).ok().map(|c| a + c))
            .ok_or_else(|| "a negative contact count".into())
    }

    /// Drops every snapshot from `snapshots` on, and the rows of a snapshot whose count was
    /// never written (a run killed while writing it).
    pub fn truncate(&mut self, snapshots: usize) -> hdf5::Result<()> {
        self.rows = self.rows_of(snapshots.min(self.len()))?;
        for d in &self.columns {
            let mut shape = d.shape();
            shape[0] = self.rows;
            d.resize(shape)?;
        }
        self.count.truncate(snapshots)
    }

    /// Appends the contacts of the current state of `sim` as snapshot `k` (which must be the
    /// next one).
    pub fn write(&mut self, k: usize, sim: &Simulation) -> hdf5::Result<()> {
        if k != self.len() {
            return Err(format!("contact snapshot {k} written after {} of them", self.len()).into());
        }
        let contacts = sim.current_contacts();
        let columns = contact_columns(&contacts, sim.state().positions());
        let (start, m) = (self.rows, contacts.len());
        let end = start + m;
        for (d, c) in self.columns.iter().zip(&columns) {
            let mut shape = d.shape();
            shape[0] = end;
            d.resize(shape)?;
            match c {
                ContactColumn::Index(v) => d.write_slice(v, s![start..end])?,
                ContactColumn::Real(v) => d.write_slice(v, s![start..end])?,
                ContactColumn::Flag(v) => {
                    let b: Vec<u8> = v.iter().map(|&x| x as u8).collect();
                    d.write_slice(&b, s![start..end])?
                }
                ContactColumn::Vector(v) => {
                    let view = ArrayView2::from_shape((m, 3), v.as_flattened()).map_err(|e| e.to_string())?;
                    d.write_slice(view, s![start..end, ..])?
                }
            }
        }
        self.count.write(k, sim.step_count(), sim.time(), &[m as i64])?;
        self.rows = end;
        Ok(())
    }
}
