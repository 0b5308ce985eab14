//! Side-by-side fits of one measurement: a set of ISF coefficient budgets and a set of
//! analytic models, each reported with the rendering error Elog and the measurement's
//! (r, s) floor (SPEC §10), the same ISF-space metrics (E₂, E∞ over every raw valid
//! sample, mean of r, g, b), its coefficient count and its wall time. The best fit of
//! each kind is the one with the lowest Elog. The CLI's
//! `specula compare`, the Pareto benchmark and the service's comparison endpoint all
//! build their tables here, so they agree.

use std::ops::ControlFlow;

use proto::{AnalyticMaterial, Comparison, ComparisonRow, IsfMaterial};

use crate::analytic::AnalyticModel;
use crate::analytic_fit::{AnalyticFitOptions, ModelKind, fit_analytic};
use crate::error::{BrdfError, Result};
use crate::fidelity::ElogSamples;
use crate::fit::{FitObserver, FitOptions, Source, fit_measurement};
use crate::measurement::Measurement;
use crate::model::IsfModel;

/// What to compare.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    /// ISF coefficient budgets (curves form, per curve).
    pub budgets: Vec<u32>,
    pub models: Vec<ModelKind>,
    /// Specular lobes of every analytic fit, 1 or 2.
    pub lobes: u32,
    /// Template of the ISF fits (its `coefficients` is replaced by each budget).
    pub isf: FitOptions,
    /// Template of the analytic fits (its `model` and `lobes` are replaced).
    pub analytic: AnalyticFitOptions,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions {
            budgets: vec![4, 8],
            models: vec![ModelKind::Ggx, ModelKind::BlinnPhong],
            lobes: 1,
            isf: FitOptions::default(),
            analytic: AnalyticFitOptions::default(),
        }
    }
}

/// The most fits one comparison runs.
pub const MAX_FITS: usize = 16;

impl CompareOptions {
    /// Parses comma-separated budgets and model names, e.g. `"4,8"` and `"ggx,ward"`.
    pub fn parse(budgets: &str, models: &str, lobes: u32) -> Result<CompareOptions> {
        let budgets = budgets
            .split(',')
            .map(str::trim)
            .filter(|b| !b.is_empty())
            .map(|b| {
                b.parse::<u32>().map_err(|_| {
                    BrdfError::param("budgets", format!("{b:?} is not a whole number"))
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let models = models
            .split(',')
            .map(str::trim)
            .filter(|m| !m.is_empty())
            .map(ModelKind::parse)
            .collect::<Result<Vec<_>>>()?;
        let opts = CompareOptions {
            budgets,
            models,
            lobes,
            ..Default::default()
        };
        opts.validate()?;
        Ok(opts)
    }

    /// Checks the budgets, the lobe count and the number of fits, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        if self.budgets.is_empty() && self.models.is_empty() {
            return Err(BrdfError::param(
                "budgets",
                "nothing to compare: give ISF budgets, analytic models or both",
            ));
        }
        if self.budgets.len() + self.models.len() > MAX_FITS {
            return Err(BrdfError::param(
                "models",
                format!(
                    "{} fits requested; one comparison runs at most {MAX_FITS}",
                    self.budgets.len() + self.models.len()
                ),
            ));
        }
        if !(1..=2).contains(&self.lobes) {
            return Err(BrdfError::param(
                "lobes",
                format!("{} must be 1 or 2", self.lobes),
            ));
        }
        for &b in &self.budgets {
            FitOptions {
                coefficients: b,
                ..self.isf
            }
            .validate()?;
        }
        Ok(())
    }
}

/// The table, and the best fit of each kind by E₂ (for a side-by-side render), as a
/// model and as its library document.
#[derive(Debug, Clone)]
pub struct CompareOutcome {
    pub rows: Vec<ComparisonRow>,
    pub best_isf: Option<(IsfModel, IsfMaterial)>,
    pub best_analytic: Option<(Vec<AnalyticModel>, AnalyticMaterial)>,
}

impl CompareOutcome {
    /// The wire form: the table and the best documents.
    pub fn to_proto(&self, measurement: &str) -> Comparison {
        Comparison {
            measurement: measurement.into(),
            rows: self.rows.clone(),
            best_isf: self.best_isf.as_ref().map(|(_, d)| d.clone()),
            best_analytic: self.best_analytic.as_ref().map(|(_, d)| d.clone()),
        }
    }
}

/// Runs every fit of `opts` on `m` (read from `source`), in order (ISF budgets, then
/// analytic models). `observer` watches each ISF fit and may stop it early (it then
/// keeps its best model so far); `progress` is told each finished row and may stop the
/// comparison early; the rows so far are returned.
pub fn compare(
    m: &Measurement,
    source: &Source,
    opts: &CompareOptions,
    observer: &dyn FitObserver,
    progress: &dyn Fn(&ComparisonRow) -> ControlFlow<()>,
) -> Result<CompareOutcome> {
    opts.validate()?;
    let mut out = CompareOutcome {
        rows: Vec::new(),
        best_isf: None,
        best_analytic: None,
    };
    let samples = ElogSamples::from_measurement(m);
    let floor = samples.floor().overall;
    let mut best_isf_elog = f64::INFINITY;
    let mut best_analytic_elog = f64::INFINITY;
    for &coefficients in &opts.budgets {
        let fit_opts = FitOptions {
            coefficients,
            ..opts.isf
        };
        let (_, fit) = fit_measurement(m, &fit_opts, observer)?;
        let report = &fit.report;
        let row = ComparisonRow {
            method: format!("isf {:?} {coefficients}", report.form).to_lowercase(),
            kind: "isf".into(),
            coefficients: report.coefficients,
            e2: mean(report.channels.iter().map(|c| c.e2_raw)),
            einf: mean(report.channels.iter().map(|c| c.einf_raw)),
            wall_ms: report.wall_ms,
            elog: Some(samples.elog_of_model(&fit.model).overall),
            elog_floor: Some(floor),
        };
        let elog = row.elog.unwrap_or(f64::INFINITY);
        if elog < best_isf_elog || out.best_isf.is_none() {
            best_isf_elog = elog;
            let name = format!(
                "{} ({})",
                source.name.as_deref().unwrap_or("measurement"),
                row.method
            );
            let doc = fit.material(Some(name), source.clone(), &fit_opts);
            out.best_isf = Some((fit.model, doc));
        }
        let stop = progress(&row).is_break();
        out.rows.push(row);
        if stop {
            return Ok(out);
        }
    }
    for &model in &opts.models {
        let fit_opts = AnalyticFitOptions {
            model,
            lobes: opts.lobes,
            ..opts.analytic.clone()
        };
        let fit = fit_analytic(m, &fit_opts)?;
        let row = ComparisonRow {
            method: format!(
                "{}{}",
                model.name(),
                if opts.lobes == 2 { " x2" } else { "" }
            ),
            kind: "analytic".into(),
            coefficients: fit.parameter_count as u32,
            e2: mean(fit.errors.iter().map(|e| e.e2)),
            einf: mean(fit.errors.iter().map(|e| e.einf)),
            wall_ms: fit.wall_ms,
            elog: samples
                .elog_of_brdf(&|l, v| fit.eval(l, v))
                .map(|e| e.overall),
            elog_floor: Some(floor),
        };
        let elog = row.elog.unwrap_or(f64::INFINITY);
        if elog < best_analytic_elog || out.best_analytic.is_none() {
            best_analytic_elog = elog;
            let name = format!(
                "{} ({})",
                source.name.as_deref().unwrap_or("measurement"),
                row.method
            );
            let doc = fit.material(Some(name), source, &fit_opts)?;
            out.best_analytic = Some((fit.lobes, doc));
        }
        let stop = progress(&row).is_break();
        out.rows.push(row);
        if stop {
            return Ok(out);
        }
    }
    Ok(out)
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    sum / n.max(1) as f64
}

/// The table as CSV, one header line and one line per row.
pub fn to_csv(rows: &[ComparisonRow]) -> String {
    let mut csv = String::from("method,kind,coefficients,elog,elog_floor,e2,einf,wall_ms\n");
    let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
    for r in rows {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            r.method,
            r.kind,
            r.coefficients,
            opt(r.elog),
            opt(r.elog_floor),
            r.e2,
            r.einf,
            r.wall_ms
        ));
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_lists_are_refused_by_name() {
        let e = CompareOptions::parse("4,x", "ggx", 1).unwrap_err();
        assert!(e.to_string().contains("budgets"), "{e}");
        let e = CompareOptions::parse("4", "phong-ish", 1).unwrap_err();
        assert!(e.to_string().contains("model"), "{e}");
        let e = CompareOptions::parse("4", "ggx", 3).unwrap_err();
        assert!(e.to_string().contains("lobes"), "{e}");
        let e = CompareOptions::parse("", "", 1).unwrap_err();
        assert!(e.to_string().contains("nothing"), "{e}");
        let e = CompareOptions::parse("1000", "", 1).unwrap_err();
        assert!(e.to_string().contains("coeffs"), "{e}");
        assert!(CompareOptions::parse("4, 8", "ggx, ward", 2).is_ok());
    }

    #[test]
    fn csv_has_one_line_per_row() {
        let row = ComparisonRow {
            method: "ggx".into(),
            kind: "analytic".into(),
            coefficients: 8,
            e2: 0.5,
            einf: 1.5,
            wall_ms: 10.0,
            elog: Some(0.02),
            elog_floor: None,
        };
        let csv = to_csv(&[row.clone(), row]);
        assert_eq!(csv.lines().count(), 3);
        assert!(csv.lines().nth(1).unwrap().starts_with("ggx,analytic,8,"));
    }
}
