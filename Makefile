# Two commands on a fresh machine (python3, pip, make): `make demo` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
TEST_STAMP := $(VENV)/.installed-test-stamp

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip setuptools wheel
	$(PY) -m pip install --quiet -e '.[test]'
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
# the Ray cluster of test_sweep).
test: $(TEST_STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile

bench: $(STAMP)
	$(PY) bench/bench_ddr.py
	$(PY) bench/bench_sweep.py
	$(PY) bench/bench_video.py
	$(PY) bench/bench_cli.py

clean:
	rm -rf $(VENV) build *.egg-info
