# make demo: the main job on the shipped example; make test: the whole suite.
# Each creates .venv on first use and installs the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEMO_OUT ?= demo-out

.PHONY: demo test bench mutate clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,face,dask,pose]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/mocap demo -o $(DEMO_OUT) --force

# pytest exits 5 when it collected no tests: that is a failure here.
test: $(STAMP)
	$(BIN)/python -m pytest -q; status=$$?; \
	if [ $$status -eq 5 ]; then echo "error: pytest collected no tests"; exit 1; fi; exit $$status

bench: $(STAMP)
	$(BIN)/python bench/formats.py
	$(BIN)/python bench/batch.py
	$(BIN)/python bench/filters.py
	$(BIN)/python bench/record.py
	$(BIN)/python bench/accuracy.py
	$(BIN)/python bench/exchange.py $(if $(BLENDER_PYTHON),--blender $(BLENDER_PYTHON))
	$(BIN)/python bench/pose.py

# Mutation testing of the core modules (slow: about an hour on 2 cores); scores with `mutmut results`.
mutate: $(STAMP)
	$(BIN)/mutmut run --max-children 2

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache mutants
