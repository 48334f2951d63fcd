//! Data: a table of inputs → one target, the min-max mapping of Eq. (23) (MATLAB
//! `mapminmax`), and the random division into training, validation and test rows
//! (MATLAB `dividerand`).
use crate::error::GaannError;
use crate::settings::SplitRatios;
use gyrowheel_estimator::model::MinMax;
use rand::seq::SliceRandom;
use rand::Rng;

/// A table for one network: `n_i` input columns and one target column, all the same
/// length. Physical (SI) units.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The input columns' names (`phi_x`, `phi_y`, `omega_s` for the paper's networks).
    pub input_names: Vec<String>,
    /// One vector per input column.
    pub inputs: Vec<Vec<f64>>,
    /// The target column's name (`delta_rex`, …).
    pub target_name: String,
    /// The target, one value per row.
    pub target: Vec<f64>,
}

impl Dataset {
    /// A dataset; nothing is checked until [`Dataset::check`].
    pub fn new(
        input_names: &[&str],
        inputs: Vec<Vec<f64>>,
        target_name: &str,
        target: Vec<f64>,
    ) -> Self {
        Dataset {
            input_names: input_names.iter().map(|s| s.to_string()).collect(),
            inputs,
            target_name: target_name.to_string(),
            target,
        }
    }

    /// Rows (samples).
    pub fn n_rows(&self) -> usize {
        self.target.len()
    }

    /// Input columns.
    pub fn n_inputs(&self) -> usize {
        self.inputs.len()
    }

    /// Refuses NaN/inf, constant columns and columns of different lengths.
    pub fn check(&self) -> Result<(), GaannError> {
        let n = self.target.len();
        if self.inputs.is_empty() {
            return Err(GaannError::setting(
                "inputs",
                0,
                "at least one input column is needed",
            ));
        }
        let name_of = |k: usize| {
            self.input_names
                .get(k)
                .cloned()
                .unwrap_or_else(|| format!("input {k}"))
        };
        let mut cols: Vec<(String, &[f64])> = (0..self.inputs.len())
            .map(|k| (name_of(k), self.inputs[k].as_slice()))
            .collect();
        cols.push((self.target_name.clone(), self.target.as_slice()));
        for (name, c) in &cols {
            if c.len() != n {
                return Err(GaannError::LengthMismatch {
                    column: name.clone(),
                    len: c.len(),
                    expected: n,
                });
            }
            if let Some((row, &value)) = c.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(GaannError::NonFinite {
                    column: name.clone(),
                    row,
                    value,
                });
            }
        }
        for (name, c) in &cols {
            if let Some(&first) = c.first() {
                if c.iter().all(|&v| v == first) {
                    return Err(GaannError::ConstantColumn {
                        column: name.clone(),
                        value: first,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Fits the mapping of Eq. (23) to a column: its min and max (NaN-free input).
pub fn fit_minmax(x: &[f64]) -> MinMax {
    let mut xmin = f64::INFINITY;
    let mut xmax = f64::NEG_INFINITY;
    for &v in x {
        xmin = xmin.min(v);
        xmax = xmax.max(v);
    }
    MinMax { xmin, xmax }
}

/// Eq. (23), mapminmax to [−1, 1]: `y = 2 (x − xmin)/(xmax − xmin) − 1`; a constant
/// (or non-finite) range uses gain 1: `y = (x − xmin) − 1`, as mapminmax does.
#[inline]
pub fn map_value(m: &MinMax, x: f64) -> f64 {
    let range = m.xmax - m.xmin;
    if range > 0.0 && range.is_finite() {
        2.0 * (x - m.xmin) / range - 1.0
    } else {
        (x - m.xmin) - 1.0
    }
}

/// The inverse of [`map_value`] (mapminmax `reverse`).
#[inline]
pub fn unmap_value(m: &MinMax, y: f64) -> f64 {
    let range = m.xmax - m.xmin;
    if range > 0.0 && range.is_finite() {
        (y + 1.0) * range / 2.0 + m.xmin
    } else {
        (y + 1.0) + m.xmin
    }
}

/// Row indices of the three splits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Rows trained on.
    pub train: Vec<usize>,
    /// Rows of the validation MSE (the restart kept is chosen on it).
    pub validation: Vec<usize>,
    /// Rows of the test MSE (Table 5), never seen in training.
    pub test: Vec<usize>,
}

impl Split {
    /// `dividerand`: a random permutation of the rows; the first n_train are the
    /// training rows, the next n_val validation, the rest test, with (as MATLAB)
    /// n_val = round(r_val·Q), n_test = round(r_test·Q), n_train = Q − n_val − n_test
    /// (ratios normalized by their sum). The permutation is rand's Fisher–Yates
    /// shuffle from the given RNG (not MATLAB's randperm stream).
    pub fn random<R: Rng + ?Sized>(
        n_rows: usize,
        ratios: &SplitRatios,
        rng: &mut R,
    ) -> Result<Split, GaannError> {
        let total = ratios.train + ratios.validation + ratios.test;
        if !(total > 0.0 && total.is_finite()) || ratios.train <= 0.0 {
            return Err(GaannError::setting(
                "split",
                format!("{ratios:?}"),
                "fractions must be ≥ 0 with train > 0",
            ));
        }
        let n_val = (ratios.validation / total * n_rows as f64).round() as usize;
        let n_test = (ratios.test / total * n_rows as f64).round() as usize;
        let need = |split: &str, needed: usize| GaannError::TooFewRows {
            rows: n_rows,
            needed,
            split: split.to_string(),
        };
        // Minimum rows: 2 for training, 1 for each split with a positive fraction.
        let min_rows = 2 + usize::from(ratios.validation > 0.0) + usize::from(ratios.test > 0.0);
        if n_rows < min_rows {
            return Err(need("whole", min_rows));
        }
        if ratios.validation > 0.0 && n_val == 0 {
            return Err(need(
                "validation",
                (total / ratios.validation * 0.5).ceil() as usize,
            ));
        }
        if ratios.test > 0.0 && n_test == 0 {
            return Err(need("test", (total / ratios.test * 0.5).ceil() as usize));
        }
        if n_val + n_test + 2 > n_rows {
            return Err(need("training", n_val + n_test + 2));
        }
        let mut perm: Vec<usize> = (0..n_rows).collect();
        perm.shuffle(rng);
        let n_train = n_rows - n_val - n_test;
        Ok(Split {
            train: perm[..n_train].to_vec(),
            validation: perm[n_train..n_train + n_val].to_vec(),
            test: perm[n_train + n_val..].to_vec(),
        })
    }
}

/// Rows of one split, mapped to [−1, 1], laid out for the kernels: `u` is
/// column-major (n × n_i: `u[i * n + s]` is input i of sample s), `t` the mapped target.
#[derive(Debug, Clone, PartialEq)]
pub struct MappedSet {
    /// Samples.
    pub n: usize,
    /// Inputs per sample.
    pub n_inputs: usize,
    /// Mapped inputs, column-major.
    pub u: Vec<f64>,
    /// Mapped targets.
    pub t: Vec<f64>,
}

impl MappedSet {
    /// Maps the given rows of `data` with the given mappings.
    pub fn new(data: &Dataset, rows: &[usize], input_map: &[MinMax], target_map: &MinMax) -> Self {
        let n = rows.len();
        let n_i = data.n_inputs();
        let mut u = vec![0.0; n * n_i];
        for i in 0..n_i {
            for (s, &r) in rows.iter().enumerate() {
                u[i * n + s] = map_value(&input_map[i], data.inputs[i][r]);
            }
        }
        let t = rows
            .iter()
            .map(|&r| map_value(target_map, data.target[r]))
            .collect();
        MappedSet {
            n,
            n_inputs: n_i,
            u,
            t,
        }
    }

    /// Input vector of sample `s`.
    pub fn row(&self, s: usize, out: &mut [f64]) {
        for i in 0..self.n_inputs {
            out[i] = self.u[i * self.n + s];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mapminmax_semantics() {
        let m = fit_minmax(&[2.0, 4.0, 3.0]);
        assert_eq!(
            m,
            MinMax {
                xmin: 2.0,
                xmax: 4.0
            }
        );
        assert_eq!(map_value(&m, 2.0), -1.0);
        assert_eq!(map_value(&m, 4.0), 1.0);
        assert_eq!(map_value(&m, 3.0), 0.0);
        assert!((unmap_value(&m, map_value(&m, 3.7)) - 3.7).abs() < 1e-15);
        let c = MinMax {
            xmin: 5.0,
            xmax: 5.0,
        };
        assert_eq!(map_value(&c, 5.0), -1.0);
        assert_eq!(map_value(&c, 6.0), 0.0);
        assert_eq!(unmap_value(&c, -1.0), 5.0);
    }

    #[test]
    fn dividerand_287_gives_229_29_29_and_is_a_permutation() {
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(7);
        let s = Split::random(287, &SplitRatios::default(), &mut rng).unwrap();
        assert_eq!(
            (s.train.len(), s.validation.len(), s.test.len()),
            (229, 29, 29)
        );
        let mut all: Vec<usize> = s
            .train
            .iter()
            .chain(&s.validation)
            .chain(&s.test)
            .copied()
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..287).collect::<Vec<_>>());
        assert_ne!(
            s.train[..10],
            (0..10).collect::<Vec<_>>()[..],
            "rows are permuted"
        );
    }

    #[test]
    fn too_few_rows_refused() {
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(7);
        let e = Split::random(3, &SplitRatios::default(), &mut rng).unwrap_err();
        assert!(matches!(e, GaannError::TooFewRows { .. }), "{e}");
        let e = Split::random(4, &SplitRatios::default(), &mut rng).unwrap_err();
        assert!(e.to_string().contains("validation"), "{e}");
        assert!(Split::random(20, &SplitRatios::default(), &mut rng).is_ok());
    }

    #[test]
    fn validate_refuses_nan_constant_and_ragged() {
        let d = Dataset::new(
            &["a", "b"],
            vec![vec![1.0, 2.0, 3.0], vec![1.0, f64::NAN, 2.0]],
            "t",
            vec![1.0, 2.0, 3.0],
        );
        let e = d.check().unwrap_err();
        assert!(
            matches!(&e, GaannError::NonFinite { column, row: 1, .. } if column == "b"),
            "{e}"
        );
        let d = Dataset::new(
            &["a", "b"],
            vec![vec![1.0, 2.0, 3.0], vec![4.0, 4.0, 4.0]],
            "t",
            vec![1.0, 2.0, 3.0],
        );
        let e = d.check().unwrap_err();
        assert!(
            matches!(&e, GaannError::ConstantColumn { column, .. } if column == "b"),
            "{e}"
        );
        let d = Dataset::new(&["a"], vec![vec![1.0, 2.0, 3.0]], "t", vec![1.0, 1.0, 1.0]);
        assert!(d.check().unwrap_err().to_string().contains("`t`"));
        let d = Dataset::new(&["a"], vec![vec![1.0, 2.0]], "t", vec![1.0, 1.0, 1.0]);
        assert!(matches!(d.check(), Err(GaannError::LengthMismatch { .. })));
    }
}
