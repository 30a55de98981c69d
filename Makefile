# make demo: the main job on the shipped example; make test: the whole suite.
# Each creates .venv on first use and installs the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEMO_OUT ?= demo-out

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	mkdir -p $(DEMO_OUT)
	$(BIN)/mocap convert examples/walk01.bvh $(DEMO_OUT)/walk01.usda --force
	$(BIN)/mocap convert examples/walk01.bvh $(DEMO_OUT)/walk01_xyz.bvh --rotation-order XYZ --force
	$(BIN)/mocap retarget examples/walk01.bvh --to performer -o $(DEMO_OUT)/walk01_performer.anim --force
	$(BIN)/mocap filter $(DEMO_OUT)/walk01_performer.anim -o $(DEMO_OUT)/walk01_smooth.anim \
		--method butterworth --cutoff 6 --report --force
	$(BIN)/mocap limits $(DEMO_OUT)/walk01_smooth.anim -o $(DEMO_OUT)/walk01_final.usda --report --force
	$(BIN)/mocap info $(DEMO_OUT)/walk01.usda
	$(BIN)/mocap info $(DEMO_OUT)/walk01_xyz.bvh
	$(BIN)/mocap info $(DEMO_OUT)/walk01_final.usda

# pytest exits 5 when it collected no tests: that is a failure here.
test: $(STAMP)
	$(BIN)/python -m pytest -q; status=$$?; \
	if [ $$status -eq 5 ]; then echo "error: pytest collected no tests"; exit 1; fi; exit $$status

bench: $(STAMP)
	$(BIN)/python bench/convert.py
	$(BIN)/python bench/filters.py
	$(BIN)/python bench/record.py

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache
