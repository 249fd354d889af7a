"""How far the fixed-point Algorithm 1 step may be from the float64
reference on identical (quantised) inputs: the tolerances of the
step-by-step equivalence tests (test_coverage_equivalence, _forgetting,
_speed_weight), each about 10x the worst deviation measured over those
tests' cases, so that an error of the tolerance's size fails (the
injected-error tests of test_coverage_equivalence show that it does).

Worst measured (build/reports/coverage_equivalence.json: 1,113 default-law
steps and 630 of each other law; the forgetting test's 8 runs of 40 steps;
the speed weighting's runs):
  centroid    1.07e-5 m (all three; 0.7 LSB of Q16.16 position)
  a-hat       2.5e-4 relative (speed weighting; the laws 1.6e-4, forgetting
              2.9e-5); absolute 4.2e-3, but only on components above 60, where
              it is 1e-4 relative; on components below AHAT_ABS / AHAT_REL
              (0.4) 4.4e-5 absolute (speed weighting; 3 LSB of Q16.16)
  cell area   7.15e-8 relative
"""

CENTROID_TOL_M = 1e-4  # 9x the worst 1.07e-5 m (was 1e-3: 93x)
AHAT_REL = 1e-3  # 4x the worst 2.5e-4 (kept)
AHAT_ABS = 4e-4  # 9x the worst 4.4e-5 on small components (was 1e-3: 23x)
AREA_REL = 7e-7  # 10x the worst 7.15e-8 (was 1e-3: 14,000x)
