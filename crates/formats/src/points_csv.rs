//! Point CSVs for `cargo xtask sdf-query`: a header `x0,x1[,x2]` then one point per row; the
//! answer adds `value,g0,g1[,g2]`.

use crate::trajectory_csv::CsvError;

/// Reads points of dimension 2 or 3 (named by the header `x0,x1` or `x0,x1,x2`).
pub fn parse(text: &str, source_name: &str) -> Result<(usize, Vec<f64>), CsvError> {
    let err = |line: u64, column: &str, message: String| {
        CsvError::new(source_name, line, column, message)
    };
    let mut reader = crate::trajectory_csv::reader(text);
    let headers = reader
        .headers()
        .map_err(|e| err(1, "-", format!("cannot read the header: {e}")))?
        .clone();
    let names: Vec<&str> = headers.iter().collect();
    let dim = match names.as_slice() {
        ["x0", "x1"] => 2,
        ["x0", "x1", "x2"] => 3,
        _ => {
            return Err(err(
                1,
                "-",
                format!(
                    "header must be `x0,x1` or `x0,x1,x2`, found `{}`",
                    names.join(",")
                ),
            ));
        }
    };
    let mut flat = Vec::new();
    for (row, record) in reader.records().enumerate() {
        let line = row as u64 + 2;
        let record = record.map_err(|e| err(line, "-", e.to_string()))?;
        if record.len() != dim {
            return Err(err(
                line,
                "-",
                format!("{} fields, expected {dim}", record.len()),
            ));
        }
        for (k, field) in record.iter().enumerate() {
            let column = format!("x{k}");
            let v: f64 = field
                .parse()
                .map_err(|_| err(line, &column, format!("`{field}` is not a number")))?;
            if !v.is_finite() {
                return Err(err(line, &column, format!("`{field}` is not finite")));
            }
            flat.push(v);
        }
    }
    if flat.is_empty() {
        return Err(err(1, "-", "no points".into()));
    }
    Ok((dim, flat))
}

/// Renders points with their values and gradients (`gradients` holds `dim` entries per point).
pub fn render(dim: usize, points: &[f64], values: &[f64], gradients: &[f64]) -> String {
    let mut s: String = (0..dim).map(|k| format!("x{k},")).collect();
    s.push_str("value");
    for k in 0..dim {
        s.push_str(&format!(",g{k}"));
    }
    s.push('\n');
    for (i, v) in values.iter().enumerate() {
        let row: Vec<String> = points[i * dim..(i + 1) * dim]
            .iter()
            .chain(std::iter::once(v))
            .chain(&gradients[i * dim..(i + 1) * dim])
            .map(|x| format!("{x:e}"))
            .collect();
        s.push_str(&row.join(","));
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_2d_and_3d_and_round_trips_through_render() {
        assert_eq!(
            parse("x0,x1\n1,2\n# c\n-0.5, 3e-1\n", "p").unwrap(),
            (2, vec![1.0, 2.0, -0.5, 0.3])
        );
        assert_eq!(parse("x0,x1,x2\n1,2,3\n", "p").unwrap().0, 3);
        let out = render(2, &[1.0, 2.0], &[0.5], &[0.6, 0.8]);
        assert_eq!(out, "x0,x1,value,g0,g1\n1e0,2e0,5e-1,6e-1,8e-1\n");
    }

    #[test]
    fn bad_files_name_line_and_column() {
        let e = parse("x0,x1\n1,2\n1,abc\n", "p.csv").unwrap_err();
        assert_eq!((e.line, e.column.as_str()), (3, "x1"));
        assert!(e.to_string().contains("p.csv"));
        assert_eq!(parse("x0,x1\n1,inf\n", "p").unwrap_err().column, "x1");
        assert!(
            parse("a,b\n1,2\n", "p")
                .unwrap_err()
                .message
                .contains("header")
        );
        assert_eq!(parse("x0,x1\n1,2,3\n", "p").unwrap_err().line, 2);
        assert!(
            parse("x0,x1\n", "p")
                .unwrap_err()
                .message
                .contains("no points")
        );
    }
}
