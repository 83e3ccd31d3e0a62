# Two commands on a fresh machine (see README):
#   make demo   set up, then render + simulate the embedded sample garments into out/
#   make test   set up, then run the test suite
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
OUT     ?= out

.PHONY: setup system-deps demo test bench clean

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
	$(BIN)/pip install -q -e '.[test]'
	$(BIN)/pip install -q -r requirements-nodeps.txt --no-deps

demo: setup
	$(BIN)/gcdata render --samples $(OUT)/assets $(OUT)/render
	$(BIN)/gcdata simulate $(OUT)/render $(OUT)/pairs
	$(BIN)/gcdata preview $(OUT)/pairs/tshirt --out $(OUT)/preview_tshirt.png

test: setup
	$(BIN)/python -m pytest -q

bench: setup
	$(BIN)/python benchmarks/render_speed.py
	$(BIN)/python benchmarks/metrics_speed.py
	$(BIN)/python benchmarks/simulate_speed.py

clean:
	rm -rf $(OUT) .pytest_cache
