"""How far the fixed-point Algorithm 1 step may be from the float64
reference on identical (quantised) inputs: the tolerances of the
step-by-step equivalence tests (test_coverage_equivalence, _forgetting,
_speed_weight, _coarsening), each about 10x the worst deviation measured
over those tests' cases, so that an error of the tolerance's size fails (the
injected-error tests of test_coverage_equivalence show that it does).

Worst measured (build/reports/coverage_equivalence.json: 1,206 default-law
steps and 645 of each other law; the forgetting test's 8 runs of 40 steps;
the speed weighting's runs; the coarsening test's 14 steps):
  centroid    1.08e-5 m (0.7 LSB of Q16.16 position)
  a-hat       5.0e-4 relative: the 5th instant-law step of a cell of 6 grid
              squares (seed 84722, robot 11, 5 cm pitch, centres rule), where
              each implementation continues from its own a-hat and the
              difference grows 1.8e-5 -> 5.0e-4 over the steps (the cell mass,
              which follows a-hat, 4.0e-4 off; the cell itself within 2e-8);
              else <= 2.5e-4 (speed weighting), forgetting 2.9e-5.
              Absolute 4.2e-3, but only on components above 60, where it is
              1e-4 relative; on components below AHAT_ABS / AHAT_REL (0.4)
              4.4e-5 (speed weighting; 3 LSB of Q16.16)
  cell area   9.4e-8 relative (least-squares law cases)
"""

CENTROID_TOL_M = 1e-4  # 9x the worst 1.08e-5 m (was 1e-3: 93x)
AHAT_REL = 1e-3  # 2x the worst 5.0e-4 (kept)
AHAT_ABS = 4e-4  # 9x the worst 4.4e-5 on small components (was 1e-3: 23x)
AREA_REL = 1e-6  # 11x the worst 9.4e-8 (was 1e-3: 10,600x)
