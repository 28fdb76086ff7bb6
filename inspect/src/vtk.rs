//! A small writer of VTK XML files (ASCII): PolyData pieces (`.vtp`) of
//! points, vertices and lines with point, cell and field data, and the
//! ParaView collection (`.pvd`) that makes them a time series. Nothing
//! here knows about recordings.

use std::fmt::Write as _;
use std::path::Path;

use crate::{InspectError, Result};

/// Values of one data array, flat (`components` per tuple).
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    F64(Vec<f64>),
    I32(Vec<i32>),
    U8(Vec<u8>),
}

impl Values {
    pub fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::I32(v) => v.len(),
            Values::U8(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn vtk_type(&self) -> &'static str {
        match self {
            Values::F64(_) => "Float64",
            Values::I32(_) => "Int32",
            Values::U8(_) => "UInt8",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct DataArray {
    pub name: String,
    pub components: usize,
    pub values: Values,
}

impl DataArray {
    pub fn scalars(name: &str, values: Values) -> Self {
        Self {
            name: name.into(),
            components: 1,
            values,
        }
    }

    pub fn vectors(name: &str, v: &[[f64; 3]]) -> Self {
        Self {
            name: name.into(),
            components: 3,
            values: Values::F64(v.iter().flatten().copied().collect()),
        }
    }
}

/// One PolyData piece. Cells are the vertices (one per point, when
/// `verts`) followed by the lines; cell data covers them in that order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PolyData {
    pub points: Vec<[f64; 3]>,
    pub verts: bool,
    pub lines: Vec<[u32; 2]>,
    pub point_data: Vec<DataArray>,
    pub cell_data: Vec<DataArray>,
    /// Whole-dataset values (e.g. `TimeValue`), one tuple each.
    pub field_data: Vec<DataArray>,
}

impl PolyData {
    pub fn vert_count(&self) -> usize {
        if self.verts { self.points.len() } else { 0 }
    }

    pub fn cell_count(&self) -> usize {
        self.vert_count() + self.lines.len()
    }
}

/// Writes `data` as an ASCII `.vtp` file.
pub fn write_vtp(path: &Path, data: &PolyData) -> Result<()> {
    let bad = |reason: String| InspectError::recording(path.display(), reason);
    let non_finite = |e: NonFinite| bad(e.to_string());
    let n = data.points.len();
    for (what, arrays, count) in [
        ("point", &data.point_data, n),
        ("cell", &data.cell_data, data.cell_count()),
        ("field", &data.field_data, 1),
    ] {
        for a in arrays {
            if a.values.len() != count * a.components {
                return Err(bad(format!(
                    "{what} data {} has {} values for {count} tuples of {}",
                    a.name,
                    a.values.len(),
                    a.components
                )));
            }
        }
    }
    if let Some(l) = data
        .lines
        .iter()
        .find(|l| l.iter().any(|&p| p as usize >= n))
    {
        return Err(bad(format!("line {l:?} refers past the {n} points")));
    }
    let mut o = String::with_capacity(64 * (n + data.lines.len()) + 1024);
    o.push_str("<?xml version=\"1.0\"?>\n");
    o.push_str(
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n<PolyData>\n",
    );
    if !data.field_data.is_empty() {
        o.push_str("<FieldData>\n");
        for a in &data.field_data {
            array(&mut o, a, Some(1)).map_err(non_finite)?;
        }
        o.push_str("</FieldData>\n");
    }
    let _ = writeln!(
        o,
        "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{}\" NumberOfLines=\"{}\" \
         NumberOfStrips=\"0\" NumberOfPolys=\"0\">",
        data.vert_count(),
        data.lines.len()
    );
    for (tag, arrays) in [
        ("PointData", &data.point_data),
        ("CellData", &data.cell_data),
    ] {
        let _ = writeln!(o, "<{tag}>");
        for a in arrays {
            array(&mut o, a, None).map_err(non_finite)?;
        }
        let _ = writeln!(o, "</{tag}>");
    }
    o.push_str("<Points>\n");
    array(&mut o, &DataArray::vectors("Points", &data.points), None).map_err(non_finite)?;
    o.push_str("</Points>\n");
    let verts: Vec<i32> = (0..data.vert_count() as i32).collect();
    cells(&mut o, "Verts", &verts, 1);
    let lines: Vec<i32> = data.lines.iter().flatten().map(|&p| p as i32).collect();
    cells(&mut o, "Lines", &lines, 2);
    o.push_str("</Piece>\n</PolyData>\n</VTKFile>\n");
    write_file(path, &o)
}

fn cells(o: &mut String, tag: &str, connectivity: &[i32], per_cell: usize) {
    let offsets: Vec<i32> = (1..=connectivity.len() / per_cell)
        .map(|c| (c * per_cell) as i32)
        .collect();
    let _ = writeln!(o, "<{tag}>");
    for (name, v) in [("connectivity", connectivity), ("offsets", &offsets)] {
        let a = DataArray::scalars(name, Values::I32(v.to_vec()));
        // Integers are always finite.
        let _ = array(o, &a, None);
    }
    let _ = writeln!(o, "</{tag}>");
}

/// A value VTK's ASCII format cannot carry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{array} value {index} is {value}, which VTK ASCII cannot carry")]
struct NonFinite {
    array: String,
    index: usize,
    value: f64,
}

fn array(
    o: &mut String,
    a: &DataArray,
    tuples: Option<usize>,
) -> std::result::Result<(), NonFinite> {
    let _ = write!(
        o,
        "<DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\"",
        a.values.vtk_type(),
        escape(&a.name),
        a.components
    );
    if let Some(t) = tuples {
        let _ = write!(o, " NumberOfTuples=\"{t}\"");
    }
    o.push_str(" format=\"ascii\">\n");
    let per_line = 3 * a.components.max(1);
    let mut k = 0;
    let mut sep = |o: &mut String| {
        k += 1;
        o.push(if k % per_line == 0 { '\n' } else { ' ' });
    };
    match &a.values {
        Values::F64(v) => {
            for (i, x) in v.iter().enumerate() {
                if !x.is_finite() {
                    return Err(NonFinite {
                        array: a.name.clone(),
                        index: i,
                        value: *x,
                    });
                }
                let _ = write!(o, "{x:e}");
                sep(o);
            }
        }
        Values::I32(v) => v.iter().for_each(|x| {
            let _ = write!(o, "{x}");
            sep(o);
        }),
        Values::U8(v) => v.iter().for_each(|x| {
            let _ = write!(o, "{x}");
            sep(o);
        }),
    }
    if !o.ends_with('\n') {
        o.push('\n');
    }
    o.push_str("</DataArray>\n");
    Ok(())
}

/// One dataset of a `.pvd` collection.
#[derive(Debug, Clone, PartialEq)]
pub struct PvdEntry {
    pub time: f64,
    /// Block index within a time step (several parts = a multiblock).
    pub part: usize,
    pub name: String,
    /// Path relative to the `.pvd` file.
    pub file: String,
}

/// Writes a ParaView collection file listing `entries`.
pub fn write_pvd(path: &Path, entries: &[PvdEntry]) -> Result<()> {
    let mut o = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" \
         byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for e in entries {
        let _ = writeln!(
            o,
            "<DataSet timestep=\"{:e}\" group=\"\" part=\"{}\" name=\"{}\" file=\"{}\"/>",
            e.time,
            e.part,
            escape(&e.name),
            escape(&e.file)
        );
    }
    o.push_str("</Collection>\n</VTKFile>\n");
    write_file(path, &o)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    protocol::output::write_file(path, |w| w.write_all(text.as_bytes()))
        .map_err(InspectError::writing)
}
