# The README's two commands: `make demo` and `make test`. Both set up what is missing first.
PY := .venv/bin/python
OUT ?= out
FREECADCMD := $(shell command -v freecadcmd || command -v FreeCADCmd || echo freecadcmd)

.PHONY: screenshots setup demo test test-core test-freecad test-freecad-objects test-freecad-models test-gui test-slow bench translations clean lock check-latest check-oldest

setup:
	@sh .ci/setup.sh

demo: setup
	mkdir -p $(OUT)
	./metamold design Resources/examples/spot.obj -o $(OUT)/spot --size 80 \
	  && echo "demo: results in $(OUT)/spot" \
	  || { rc=$$?; echo "demo: the pipeline stopped (exit $$rc); see the message above"; exit $$rc; }

# the freecadcmd suite (in two halves) and the GUI suite are single-threaded and
# independent: two at a time on 2 cores
test: setup
	$(MAKE) --no-print-directory test-core
	$(MAKE) --no-print-directory --output-sync=target -j2 test-freecad-models \
	  test-freecad-objects test-gui

# test files spread over two processes (pytest-xdist), each file kept in one
test-core:
	PYTHONPATH=. $(PY) -m pytest -q -n 2 --dist loadfile tests

# minutes each, not part of `make test`: batch on the four shared models, a 2M-face scan
test-slow: setup
	METAMOLD_SLOW=1 PYTHONPATH=. $(PY) -m pytest -q -m slow tests

test-freecad: test-freecad-objects test-freecad-models

test-freecad-objects:
	METAMOLD_TESTS=freecad_test_workbench,freecad_test_objects $(FREECADCMD) tests/run_freecad_tests.py

test-freecad-models:
	METAMOLD_TESTS=freecad_test_models,freecad_test_print $(FREECADCMD) tests/run_freecad_tests.py

test-gui:
	QTWEBENGINE_DISABLE_SANDBOX=1 METAMOLD_TESTS=gui_test_workbench \
	  xvfb-run -a -s "-screen 0 1280x1024x24" freecad tests/run_freecad_tests.py

# the pictures of README.md and docs/getting-started.md, from the last `make test-gui`
screenshots:
	@test -f test-artifacts/gs-1-design.png || { echo "screenshots: run make test-gui first"; exit 2; }
	cp test-artifacts/gs-*.png test-artifacts/design_panel.png test-artifacts/segmentation.png \
	  test-artifacts/moldability.png test-artifacts/exploded.png test-artifacts/metamolds.png \
	  test-artifacts/preferences.png test-artifacts/mold_document_window.png docs/screenshots/

bench: setup
	PYTHONPATH=. $(PY) tests/bench/run_all.py

translations:
	PYTHONPATH=. $(PY) -m MetamoldWorkbench.gui.translations

# dependency upkeep (.ci/deps.py): the locks of tested versions, and checks of the newest
# releases the requirements allow (and of their lower bounds) without the lock
lock:
	/usr/bin/python3 .ci/deps.py lock

check-latest:
	/usr/bin/python3 .ci/deps.py check-latest

check-oldest:
	/usr/bin/python3 .ci/deps.py check-oldest

clean:
	rm -rf $(OUT) .pytest_cache .venv-latest .venv-oldest
