# spacemanip — every target sets up its own environment on a machine that has only Python.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# The configuration plant, example and fmu are built for (spacemanip/data's presets): paper (default) or flight.
PRESET ?= paper
SUFFIX := $(if $(filter-out paper,$(PRESET)),-$(PRESET))
PLANT  := build/plant$(SUFFIX)

.PHONY: setup docs derive derive-check test bench lint demo tune plant example fmu wheel-check clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)  ## create .venv and install the package with its test tools

DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,docs]'
	touch $(DOCS_STAMP)

MATHJAX := docs/node_modules/mathjax/es5/tex-chtml.js
$(MATHJAX): docs/package-lock.json  ## MathJax at the lock's version and checksum, from the npm registry
	npm ci --prefix docs --no-audit --no-fund --ignore-scripts
	touch $@

docs: $(DOCS_STAMP) $(MATHJAX)  ## the documentation site (Sphinx, gallery run from examples/, MathJax bundled: it reads offline), warnings as errors, then checked in headless Chromium with the network off: build/docs/html
	rm -rf build/docs/html  # no page of an earlier build left behind (the gallery's runs are cached in docs/)
	$(VENV)/bin/sphinx-build -W --keep-going -b html -j 1 docs build/docs/html
	SPACEMANIP_DOCS_SITE=$(CURDIR)/build/docs/html SPACEMANIP_REQUIRE_BROWSER=1 $(PY) -m pytest -q -n 0 -p no:cacheprovider tests/test_docs_site.py
	@echo "docs: build/docs/html/index.html"

derive: $(STAMP)  ## regenerate generated/ from derive/ (deterministic)
	PYTHONHASHSEED=0 $(PY) -m derive

derive-check: $(STAMP)  ## fail when generated/ is not what derive/ produces now
	PYTHONHASHSEED=0 $(PY) -m derive --check

test: $(STAMP)  ## the test suite, a file per worker process on up to 4 cores (pytest-xdist)
	$(PY) -m pytest -q -n auto --maxprocesses=4 --dist loadfile

BENCH_STAMP := $(VENV)/.bench-installed
$(BENCH_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(BENCH_STAMP)

bench: $(BENCH_STAMP)  ## speed, side by side with baselines (MuJoCo's among them), as ratios; also docs/performance/bench.md
	$(PY) -m benchmarks --markdown docs/performance/bench.md

demo: $(STAMP)  ## the paper's Section 4 case: metrics, verdict, plots and data in out/paper
	$(VENV)/bin/spacemanip simulate --out out/paper

tune: $(STAMP)  ## design the gains over 1e2–1e6 N/m and write the defaults that simulate uses (exit 1, a failed verdict, is reported, not an error of make)
	$(VENV)/bin/spacemanip tune --gains spacemanip/data/gains.toml --out spacemanip/data/gains.toml --json out/tune/report.json --plots out/tune; test $$? -le 1

plant: $(STAMP)  ## the plant as C (sm_plant.h) for PRESET's variant: build/plant[-PRESET]/libspacemanip_plant.{a,so}, its headers and its case (rebuilt only when its sources change)
	$(PY) -m spacemanip.hil.build --out $(PLANT) --case $(PLANT)/$(PRESET)_case.txt --preset $(PRESET)

example: plant build/example/$(PRESET)_case  ## PRESET's case from C alone (examples/paper_case): build/example/trajectory[-PRESET].csv
	build/example/$(PRESET)_case $(PLANT)/$(PRESET)_case.txt build/example/trajectory$(SUFFIX).csv
	@echo "example: build/example/trajectory$(SUFFIX).csv"

build/example/$(PRESET)_case: examples/paper_case/main.c $(PLANT)/libspacemanip_plant.a
	mkdir -p build/example
	$${CC:-cc} -O2 -I$(PLANT) examples/paper_case/main.c $(PLANT)/libspacemanip_plant.a -lm -o $@

fmu: $(STAMP)  ## an FMI 2.0 co-simulation FMU of PRESET's plant: build/fmu[-PRESET]/spacemanip_plant.fmu
	$(PY) -m spacemanip.hil.fmu --out build/fmu$(SUFFIX) --preset $(PRESET)

RELEASE_STAMP := $(VENV)/.release-installed
$(RELEASE_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,release]'
	touch $(RELEASE_STAMP)

WHEEL := build/wheel-check
wheel-check: $(RELEASE_STAMP)  ## sdist, then the wheel built from it (the compile's progress shown), repaired to manylinux and checked by auditwheel, installed in a fresh venv and run (the paper's case with its own compiled model, a shipped campaign); pip on Python 3.12 and 3.13 must take it too
	rm -rf $(WHEEL) && mkdir -p $(WHEEL)
	$(PY) -m build --outdir $(WHEEL)/dist .
	PATH=$(CURDIR)/$(VENV)/bin:$$PATH $(VENV)/bin/auditwheel repair --wheel-dir $(WHEEL)/wheelhouse $(WHEEL)/dist/spacemanip-*-py3-none-linux_*.whl
	$(VENV)/bin/auditwheel show $(WHEEL)/wheelhouse/spacemanip-*.whl | tee $(WHEEL)/show.txt
	$(PY) release/check_wheel.py $(WHEEL)/wheelhouse $(WHEEL)/show.txt
	$(PYTHON) -m venv $(WHEEL)/venv
	$(WHEEL)/venv/bin/pip install --quiet $(WHEEL)/wheelhouse/spacemanip-*.whl
	for v in 3.12 3.13; do $(PY) -m pip install --quiet --dry-run --ignore-installed --only-binary=:all: \
	  --python-version $$v --target $(WHEEL)/py$$v $(WHEEL)/wheelhouse/spacemanip-*.whl && echo "wheel-check: pip on Python $$v takes the wheel and finds every dependency" || exit 1; done
	run=$$(mktemp -d) && cd $$run && SPACEMANIP_CACHE=$$run/cache $(CURDIR)/$(WHEEL)/venv/bin/spacemanip simulate --quiet --out paper \
	  && { test -z "$$(find $$run/cache -name '*.so' 2>/dev/null)" || { echo "wheel-check: the wheel's own library was not used (it compiled into the cache)"; exit 1; }; } \
	  && $(CURDIR)/$(WHEEL)/venv/bin/spacemanip --version \
	  && $(CURDIR)/$(WHEEL)/venv/bin/spacemanip keys surface > /dev/null \
	  && $(CURDIR)/$(WHEEL)/venv/bin/spacemanip tune --help > /dev/null \
	  && $(CURDIR)/$(WHEEL)/venv/bin/spacemanip campaign run paper_envelope --runs 4 --workers 1 --out envelope \
	  && $(CURDIR)/$(WHEEL)/venv/bin/spacemanip campaign report envelope \
	  && $(CURDIR)/$(WHEEL)/venv/bin/python -c "import importlib.util as u, sys; \
	  bad = [m for m in ('derive', 'generated', 'gain_design', 'sympy') if u.find_spec(m)]; \
	  sys.exit(f'installed beside the wheel: {bad}' if bad else 0)" && ls paper envelope/report && rm -rf $$run
	$(VENV)/bin/cibuildwheel --print-build-identifiers --platform linux --archs x86_64,aarch64
	$(VENV)/bin/cibuildwheel --print-build-identifiers --platform macos --archs x86_64,arm64

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build
