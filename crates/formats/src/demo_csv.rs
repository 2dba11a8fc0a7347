//! A demonstration of the robot study as CSV (`docs/skill-script-format.md`, "The
//! demonstrations"): one row per sample, the columns `t`, the arm's joints `q1`..`q7` (rad),
//! the TCP's position `tcp_x tcp_y tcp_z` (m, base frame) and orientation
//! `tcp_qw tcp_qx tcp_qy tcp_qz` (unit quaternion), then one column per joint of the kitchen
//! (named as in the scene: `door`, `lower-rack`, ...).

use crate::trajectory_csv::{CsvError, with_headers};

/// The fixed leading columns.
pub const COLUMNS: [&str; 15] = [
    "t", "q1", "q2", "q3", "q4", "q5", "q6", "q7", "tcp_x", "tcp_y", "tcp_z", "tcp_qw", "tcp_qx",
    "tcp_qy", "tcp_qz",
];

/// A demonstration's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoTable {
    /// Seconds from the start, increasing.
    pub times: Vec<f64>,
    /// The arm's joints.
    pub joints: Vec<[f64; 7]>,
    /// The TCP: `[x, y, z, qw, qx, qy, qz]`.
    pub tcp: Vec<[f64; 7]>,
    /// The kitchen's joints by name, one value per sample each.
    pub scene: Vec<(String, Vec<f64>)>,
}

/// The table as CSV text (shortest round-trip numbers), which [`parse`] reads back exactly.
pub fn render(table: &DemoTable) -> String {
    let mut out = COLUMNS.join(",");
    for (name, _) in &table.scene {
        out.push(',');
        out.push_str(name);
    }
    out.push('\n');
    for (k, t) in table.times.iter().enumerate() {
        let mut row = vec![t.to_string()];
        row.extend(table.joints[k].iter().map(f64::to_string));
        row.extend(table.tcp[k].iter().map(f64::to_string));
        row.extend(table.scene.iter().map(|(_, v)| v[k].to_string()));
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// Parses demonstration CSV text; `source_name` names it in errors. The fixed columns must
/// come first, in order; every value must be finite and the times increasing.
pub fn parse(text: &str, source_name: &str) -> Result<DemoTable, CsvError> {
    let err = |line: u64, column: &str, message: String| {
        CsvError::new(source_name, line, column, message)
    };
    let (mut reader, headers) = with_headers(text, source_name)?;
    for (k, want) in COLUMNS.iter().enumerate() {
        if headers.get(k) != Some(*want) {
            return Err(err(
                1,
                headers.get(k).unwrap_or("-"),
                format!("column {} must be {want}", k + 1),
            ));
        }
    }
    let names: Vec<String> = headers
        .iter()
        .skip(COLUMNS.len())
        .map(String::from)
        .collect();
    for (k, n) in names.iter().enumerate() {
        if n.is_empty() || COLUMNS.contains(&n.as_str()) || names[..k].contains(n) {
            return Err(err(
                1,
                n,
                "a kitchen joint needs a new, non-empty name".into(),
            ));
        }
    }
    let mut table = DemoTable {
        times: Vec::new(),
        joints: Vec::new(),
        tcp: Vec::new(),
        scene: names.into_iter().map(|n| (n, Vec::new())).collect(),
    };
    for (i, record) in reader.records().enumerate() {
        let line = i as u64 + 2;
        let record = record.map_err(|e| err(line, "-", e.to_string()))?;
        if record.len() != headers.len() {
            return Err(err(
                line,
                "-",
                format!("{} fields, the header has {}", record.len(), headers.len()),
            ));
        }
        let mut values = Vec::with_capacity(record.len());
        for (field, name) in record.iter().zip(headers.iter()) {
            let v: f64 = field
                .parse()
                .map_err(|_| err(line, name, format!("{field:?} is not a number")))?;
            if !v.is_finite() {
                return Err(err(line, name, format!("{field} is not finite")));
            }
            values.push(v);
        }
        if table.times.last().is_some_and(|&t| values[0] <= t) {
            return Err(err(line, "t", "the times must increase".into()));
        }
        table.times.push(values[0]);
        table.joints.push(std::array::from_fn(|k| values[1 + k]));
        table.tcp.push(std::array::from_fn(|k| values[8 + k]));
        for (k, (_, column)) in table.scene.iter_mut().enumerate() {
            column.push(values[COLUMNS.len() + k]);
        }
    }
    if table.times.is_empty() {
        return Err(err(1, "-", "no samples".into()));
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> DemoTable {
        DemoTable {
            times: vec![0.0, 0.1],
            joints: vec![[0.1, -0.7, 0.0, -2.3, 0.0, 1.5, 0.7]; 2],
            tcp: vec![
                [0.3, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0],
                [0.31, 1e-17, 0.5, 0.0, 1.0, 0.0, 0.0],
            ],
            scene: vec![("door".into(), vec![0.0, 0.087266])],
        }
    }

    #[test]
    fn a_table_reads_back_to_the_same_bits() {
        let t = table();
        assert_eq!(parse(&render(&t), "t").unwrap(), t);
    }

    #[test]
    fn bad_files_say_where() {
        let text = render(&table());
        let e = parse(&text.replace("0.087266", "nan"), "f").unwrap_err();
        assert_eq!((e.line, e.column.as_str()), (3, "door"));
        let e = parse(&text.replace("tcp_qw", "w"), "f").unwrap_err();
        assert_eq!((e.line, e.column.as_str()), (1, "w"));
        let e = parse(&text.replace("\n0.1,", "\n0,"), "f").unwrap_err();
        assert_eq!((e.line, e.column.as_str()), (3, "t"));
        let e = parse(&text.replace(",door", ",q1"), "f").unwrap_err();
        assert_eq!(e.column, "q1");
        assert!(parse(COLUMNS.join(",").as_str(), "f").is_err());
    }
}
