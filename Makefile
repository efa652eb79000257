# Two commands on a fresh machine (python3, pip, make): `make demo` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
TEST_STAMP := $(VENV)/.installed-test-stamp

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip setuptools wheel
	$(PY) -m pip install --quiet -e .
	touch $(STAMP)

# A DDR on MuJoCo physics following Example 14.17's flat-output plan, time-scaled rest to rest over
# 30 s so it peaks at 1.13 m/s, a speed a Pioneer-class robot reaches (the book's tf = 1 s asks for
# 18 m/s); writes renders/ddr-flatness/{metrics.json,trajectory.npz,plot.png,video.mp4}, the video
# at 3x real time.
demo: $(STAMP)
	$(VENV)/bin/nhsim run ddr-flatness --set tf=30 --set timing=smooth --video --speed 3

# The test extras add Ray, so the sweep's Ray executor is tested against the local one.
$(TEST_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,ray]'
	touch $(TEST_STAMP)

# Two workers, one per core of the CI machine; a test file stays on one worker (module fixtures,
# the Ray cluster of test_sweep). Then the numerics-heavy files again with numpy's baseline SIMD
# kernels (numpy picks AVX2 or AVX-512 kernels at run time, which round sums differently): their
# tolerances must hold on any CPU.
NUMERIC_TESTS := tests/test_rate_loop.py tests/test_planners_ideal.py tests/test_batch_plant.py \
	tests/test_dop853.py tests/test_kinematics.py tests/test_integrate.py tests/test_drift_parts.py \
	tests/test_flatness.py tests/test_stack.py tests/test_com_offset.py tests/test_readme.py

test: $(TEST_STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile
	NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4" $(PY) -m pytest -q -n 2 --dist loadfile $(NUMERIC_TESTS)

bench: $(STAMP)
	$(PY) bench/bench_ddr.py
	$(PY) bench/bench_sweep.py
	$(PY) bench/bench_video.py
	$(PY) bench/bench_cli.py

clean:
	rm -rf $(VENV) build *.egg-info
