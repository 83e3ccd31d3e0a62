# Two commands on a fresh machine (see README):
#   make demo   set up, then render + simulate the embedded sample garments into out/
#   make test   set up, then run the test suite
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
OUT     ?= out

.PHONY: setup system-deps demo test wheel-check bench clean

# Debian's default LLVM 15 crashes Dr.Jit 1.5 (LLVM ERROR: Cannot select ... fmaximum); libllvm19 works.
system-deps:
	@if ls /usr/lib/*/libLLVM*.so.19* /usr/lib/*/libLLVM-19*.so* >/dev/null 2>&1 || ls /lib/*/libLLVM*.so.19* >/dev/null 2>&1; then \
	  echo "libLLVM 19 present"; \
	elif command -v apt-get >/dev/null 2>&1; then \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq libllvm19; \
	else echo "warning: install LLVM >= 16 (e.g. libllvm19) for Mitsuba's fast CPU backend" >&2; fi

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

setup: system-deps $(BIN)/python
	$(BIN)/pip install -q -e '.[test,train]'
	$(BIN)/pip install -q -r requirements-nodeps.txt --no-deps

demo: setup
	$(BIN)/gcdata render --samples $(OUT)/assets $(OUT)/render
	$(BIN)/gcdata simulate $(OUT)/render $(OUT)/pairs
	$(BIN)/gcdata preview $(OUT)/pairs/tshirt --out $(OUT)/preview_tshirt.png
	$(BIN)/gceval run --method ours --out $(OUT)/results

test: setup
	$(BIN)/python -m pytest -q

# The package as a user installs it: the wheel with its declared dependencies in a fresh venv, run from elsewhere.
wheel-check: setup
	rm -rf build/wheel-check && mkdir -p build/wheel-check
	$(BIN)/pip wheel -q --no-deps --no-build-isolation -w build/wheel-check/dist .
	$(PY) -m venv build/wheel-check/venv
	build/wheel-check/venv/bin/pip install -q build/wheel-check/dist/*.whl
	build/wheel-check/venv/bin/pip install -q --no-deps -r requirements-nodeps.txt
	cd build/wheel-check && venv/bin/gcdata render --samples assets render --resolution 64 --spp 4 --quiet \
	  && venv/bin/gcdata simulate render pairs --quiet \
	  && venv/bin/gceval image-metrics render/tshirt/rgb/zigzag_000.png render/tshirt_glb/rgb/zigzag_000.png \
	  && venv/bin/gceval run --method ours --resolution 64 --spp 4 --poisson-depth 6 --random-views 1 --quiet \
	  && venv/bin/gceval run --method ours --completer learned --resolution 64 --spp 4 --poisson-depth 6 \
	     --random-views 1 --quiet
	@echo "wheel-check: OK"

bench: setup
	$(BIN)/python benchmarks/render_speed.py
	$(BIN)/python benchmarks/metrics_speed.py
	$(BIN)/python benchmarks/simulate_speed.py

clean:
	rm -rf $(OUT) .pytest_cache
