# make demo: the main job on the shipped example; make test: the whole suite.
# Each creates .venv on first use and installs the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEMO_OUT ?= demo-out

.PHONY: demo test browser bench mutate clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,face,dask,pose]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/mocap demo -o $(DEMO_OUT) --force

# pytest exits 5 when it collected no tests: that is a failure here.
test: $(STAMP) browser
	$(BIN)/python -m pytest -q; status=$$?; \
	if [ $$status -eq 5 ]; then echo "error: pytest collected no tests"; exit 1; fi; exit $$status

# The page tests run a real headless browser, Debian's chromium: installed here when it is
# missing and this user may (root, or sudo without a password); else those tests fail, and
# MOCAP_SKIP_BROWSER=1 skips them knowingly.
browser:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; elif sudo -n true 2>/dev/null; then SUDO=sudo; else SUDO=none; fi; \
	  if [ "$$SUDO" != none ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "installing Debian's chromium for the browser tests"; \
	    $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium >/dev/null \
	      || { echo "error: apt-get could not install chromium"; exit 1; }; \
	  else echo "note: chromium is missing and cannot be installed here: the browser tests will fail" \
	            "(MOCAP_SKIP_BROWSER=1 skips them)"; fi; }

bench: $(STAMP)
	$(BIN)/python bench/formats.py
	$(BIN)/python bench/batch.py
	$(BIN)/python bench/filters.py
	$(BIN)/python bench/record.py
	$(BIN)/python bench/accuracy.py
	$(BIN)/python bench/exchange.py $(if $(BLENDER_PYTHON),--blender $(BLENDER_PYTHON))
	$(BIN)/python bench/pose.py
	$(BIN)/python bench/hostile.py
	$(BIN)/python bench/real_kinect.py
	$(BIN)/python bench/fusion.py
	$(BIN)/python bench/feet.py
	$(BIN)/python bench/rigmap.py
	$(BIN)/python bench/live.py
	$(BIN)/python bench/webcam_real.py

# Mutation testing of the core modules (slow: about an hour on 2 cores); scores with `mutmut results`.
mutate: $(STAMP)
	$(BIN)/mutmut run --max-children 2

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache mutants
