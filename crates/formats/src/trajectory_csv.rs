//! Trajectory CSV files, the exchange format of `cargo xtask metrics`.
//!
//! A header row names the columns: `t` (time, strictly increasing), the state `x0 … x{D−1}`,
//! and optionally the base velocity `fc0 … fc{D−1}` with the modulated velocity
//! `fm0 … fm{D−1}` (both or neither, for VM) and `gamma`, the ground-truth signed distance at
//! each state (for `D_min`). Columns may come in any order; every value must be a finite number.

use fields::{Samples, Trajectory, TrajectoryError};

/// A trajectory read from CSV, with the optional columns it carried.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryFile {
    /// Times and states.
    pub trajectory: Trajectory,
    /// `fc*` columns: the base field's velocity at each state.
    pub base_velocities: Option<Samples>,
    /// `fm*` columns: the modulated field's velocity at each state.
    pub modulated_velocities: Option<Samples>,
    /// `gamma` column: signed distance at each state.
    pub gamma: Option<Vec<f64>>,
}

/// A CSV file that cannot be used, located by line (1 = header) and column name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}: line {line}, column `{column}`: {message}")]
pub struct CsvError {
    /// The file (or label) read.
    pub source_name: String,
    /// 1-based line number.
    pub line: u64,
    /// Column name (or `-` when the whole line is at fault).
    pub column: String,
    /// What is wrong.
    pub message: String,
}

impl CsvError {
    /// An error at `line` (1 = header), `column` (or `-`).
    pub fn new(source_name: &str, line: u64, column: &str, message: String) -> Self {
        Self {
            source_name: source_name.to_string(),
            line,
            column: column.to_string(),
            message,
        }
    }
}

/// A reader of `text` in the exchange files' dialect with its header row read; an unreadable
/// header is an error at line 1 of `source_name`.
pub(crate) fn with_headers<'a>(
    text: &'a str,
    source_name: &str,
) -> Result<(csv::Reader<&'a [u8]>, csv::StringRecord), CsvError> {
    let mut reader = reader(text);
    let headers = reader
        .headers()
        .map_err(|e| CsvError::new(source_name, 1, "-", format!("cannot read the header: {e}")))?
        .clone();
    Ok((reader, headers))
}

/// The CSV dialect of every exchange file: a header row, fields trimmed, `#` comments.
pub(crate) fn reader(text: &str) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes())
}

#[derive(Clone, Copy, PartialEq)]
enum Role {
    Time,
    State(usize),
    Base(usize),
    Modulated(usize),
    Gamma,
}

fn role(name: &str) -> Option<Role> {
    let indexed = |prefix: &str| -> Option<usize> {
        let rest = name.strip_prefix(prefix)?;
        // Plain decimal indices only ("x01" would make the order ambiguous).
        if rest.is_empty() || (rest.len() > 1 && rest.starts_with('0')) {
            return None;
        }
        rest.parse().ok()
    };
    match name {
        "t" => Some(Role::Time),
        "gamma" => Some(Role::Gamma),
        _ => indexed("fc")
            .map(Role::Base)
            .or_else(|| indexed("fm").map(Role::Modulated))
            .or_else(|| indexed("x").map(Role::State)),
    }
}

/// Parses trajectory CSV text; `source_name` names it in errors.
pub fn parse(text: &str, source_name: &str) -> Result<TrajectoryFile, CsvError> {
    let err = |line: u64, column: &str, message: String| {
        CsvError::new(source_name, line, column, message)
    };
    let (mut reader, headers) = with_headers(text, source_name)?;
    let mut roles = Vec::with_capacity(headers.len());
    for h in headers.iter() {
        let r = role(h).ok_or_else(|| {
            err(
                1,
                h,
                "unknown column (expected t, x0.., fc0.., fm0.., gamma)".into(),
            )
        })?;
        if roles.contains(&r) {
            return Err(err(1, h, "duplicate column".into()));
        }
        roles.push(r);
    }
    let count = |f: fn(&Role) -> Option<usize>| -> Result<usize, CsvError> {
        let mut idx: Vec<usize> = roles.iter().filter_map(f).collect();
        idx.sort_unstable();
        match idx.iter().enumerate().find(|(i, v)| i != *v) {
            Some((i, _)) => Err(err(
                1,
                "-",
                format!("column index {i} is missing from a group"),
            )),
            None => Ok(idx.len()),
        }
    };
    let dim = count(|r| {
        if let Role::State(i) = r {
            Some(*i)
        } else {
            None
        }
    })?;
    let n_fc = count(|r| {
        if let Role::Base(i) = r {
            Some(*i)
        } else {
            None
        }
    })?;
    let n_fm = count(|r| {
        if let Role::Modulated(i) = r {
            Some(*i)
        } else {
            None
        }
    })?;
    if !roles.contains(&Role::Time) {
        return Err(err(1, "t", "the time column `t` is required".into()));
    }
    if dim == 0 {
        return Err(err(
            1,
            "x0",
            "at least one state column x0 is required".into(),
        ));
    }
    for (n, label) in [(n_fc, "fc0"), (n_fm, "fm0")] {
        if n != 0 && n != dim {
            return Err(err(
                1,
                label,
                format!("{n} velocity columns for a {dim}-dimensional state"),
            ));
        }
    }
    if (n_fc == 0) != (n_fm == 0) {
        return Err(err(
            1,
            "-",
            "fc* and fm* columns must be given together".into(),
        ));
    }
    let has_gamma = roles.contains(&Role::Gamma);

    let mut times = Vec::new();
    let mut states = Vec::new();
    let mut fc = Vec::new();
    let mut fm = Vec::new();
    let mut gamma = Vec::new();
    let mut row_state = vec![0.0; dim];
    let mut row_fc = vec![0.0; n_fc];
    let mut row_fm = vec![0.0; n_fm];
    let mut lines = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            err(line, "-", format!("{e}"))
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let mut t = 0.0;
        let mut g = 0.0;
        for ((value, role), column) in record.iter().zip(&roles).zip(headers.iter()) {
            let v: f64 = value
                .parse()
                .map_err(|_| err(line, column, format!("cannot parse `{value}` as a number")))?;
            if !v.is_finite() {
                return Err(err(line, column, format!("`{value}` is not finite")));
            }
            match *role {
                Role::Time => t = v,
                Role::State(i) => row_state[i] = v,
                Role::Base(i) => row_fc[i] = v,
                Role::Modulated(i) => row_fm[i] = v,
                Role::Gamma => g = v,
            }
        }
        times.push(t);
        states.extend_from_slice(&row_state);
        fc.extend_from_slice(&row_fc);
        fm.extend_from_slice(&row_fm);
        gamma.push(g);
        lines.push(line);
    }
    if times.is_empty() {
        return Err(err(2, "-", "the file has a header but no data rows".into()));
    }
    let at = |index: usize| lines.get(index).copied().unwrap_or(0);
    let traj_err = |e: TrajectoryError| match e {
        TrajectoryError::TimeNotIncreasing {
            index,
            previous,
            current,
        } => err(
            at(index),
            "t",
            format!("time must increase strictly ({previous} then {current})"),
        ),
        other => err(0, "-", other.to_string()),
    };
    let samples = |d: usize, data: Vec<f64>| Samples::from_flat(d, data).map_err(traj_err);
    let trajectory = Trajectory::new(times, samples(dim, states)?).map_err(traj_err)?;
    let (base_velocities, modulated_velocities) = if n_fc > 0 {
        (Some(samples(dim, fc)?), Some(samples(dim, fm)?))
    } else {
        (None, None)
    };
    Ok(TrajectoryFile {
        trajectory,
        base_velocities,
        modulated_velocities,
        gamma: has_gamma.then_some(gamma),
    })
}

/// Renders a trajectory (and optional columns) as CSV, with numbers in shortest round-trip form.
pub fn render(file: &TrajectoryFile) -> String {
    let traj = &file.trajectory;
    let dim = traj.dim();
    let mut header = vec!["t".to_string()];
    header.extend((0..dim).map(|i| format!("x{i}")));
    if file.base_velocities.is_some() && file.modulated_velocities.is_some() {
        header.extend((0..dim).map(|i| format!("fc{i}")));
        header.extend((0..dim).map(|i| format!("fm{i}")));
    }
    if file.gamma.is_some() {
        header.push("gamma".into());
    }
    let mut out = header.join(",");
    out.push('\n');
    for i in 0..traj.len() {
        let mut row = vec![traj.times()[i].to_string()];
        row.extend(traj.states().get(i).iter().map(f64::to_string));
        if let (Some(fc), Some(fm)) = (&file.base_velocities, &file.modulated_velocities) {
            row.extend(fc.get(i).iter().map(f64::to_string));
            row.extend(fm.get(i).iter().map(f64::to_string));
        }
        if let Some(g) = &file.gamma {
            row.push(g[i].to_string());
        }
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}
