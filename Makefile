# The README's two commands: `make demo` (set up, run the main job) and `make test` (set up, run the suite).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# bpy 4.2 LTS: a second environment in which `make test` runs tests/addon again (the Blender API
# moved between 4.2 and 5.0). Its own lock file; the same numpy 1.26.4.
VENV42 := .venv-bpy42
PY42 := $(VENV42)/bin/python
STAMP42 := $(VENV42)/.installed
NUMPY_CHECK := import numpy, sys; v = numpy.__version__; sys.exit(0 if v == '1.26.4' else 'numpy ' + v + ' got in: must stay 1.26.4')

.PHONY: setup setup-bpy42 test demo bench bench-accuracy extension clean

setup: $(STAMP)

$(STAMP): requirements.lock pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -r requirements.lock
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	$(PY) -c "$(NUMPY_CHECK)"
	touch $@

setup-bpy42: $(STAMP42)

$(STAMP42): requirements-bpy42.lock pyproject.toml
	test -x $(PY42) || $(PYTHON) -m venv $(VENV42)
	$(PY42) -m pip install -q -r requirements-bpy42.lock
	$(PY42) -m pip install -q --no-deps --no-build-isolation -e .
	$(PY42) -c "$(NUMPY_CHECK)"
	touch $@

test: $(STAMP) $(STAMP42)
	$(PY) -m pytest -q tests
	$(PY42) -m pytest -q tests/addon

# The main job: bake the shipped Cornell box with the batch command, then render the baked result
# (the Radiosity colour attribute as emission, lights off) to out/cornell_box.png.
demo: $(STAMP)
	$(VENV)/bin/radiosity-bake blend_scenes/cornell_box.blend --quality medium --target both --output out
	$(PY) tools/render_demo.py out/cornell_box.blend out/cornell_box.png

# Benchmark-only pins (pyradiance, for the Radiance cross-check) go into .venv on top of the lock file.
BENCH_STAMP := $(VENV)/.bench-installed

$(BENCH_STAMP): $(STAMP) benchmarks/requirements-bench.txt
	$(PY) -m pip install -q -r benchmarks/requirements-bench.txt
	$(PY) -c "$(NUMPY_CHECK)"
	touch $@

# bench: the preset speed table (~1 min). bench-accuracy: the accuracy/time study against the cached
# Cornell reference and Cycles (~20 min), then Radiance's cross-check of that reference (~9 min).
bench: $(BENCH_STAMP)
	$(PY) benchmarks/solve_speed.py

bench-accuracy: $(BENCH_STAMP)
	$(PY) benchmarks/accuracy_vs_time.py
	$(PY) benchmarks/radiance_check.py

# The installable zips in dist/, one per platform and Blender range (tools/build_extension.py).
extension: $(STAMP)
	$(PY) tools/build_extension.py

clean:
	rm -rf $(VENV) $(VENV42) out dist .cache
