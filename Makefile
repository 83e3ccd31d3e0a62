# Two commands on a fresh machine (see README):
#   make demo   set up, then render + simulate the embedded sample garments into out/
#   make test   set up, then run the test suite
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
OUT     ?= out

.PHONY: setup system-deps report-deps demo test test-slow test-blas lint typecheck wheel-check bench clean method-env configs nerfstudio-venv

# Debian's default LLVM 15 crashes Dr.Jit 1.5 (LLVM ERROR: Cannot select ... fmaximum); libllvm19 works.
system-deps:
	@if ls /usr/lib/*/libLLVM*.so.19* /usr/lib/*/libLLVM-19*.so* >/dev/null 2>&1 || ls /lib/*/libLLVM*.so.19* >/dev/null 2>&1; then \
	  echo "libLLVM 19 present"; \
	elif command -v apt-get >/dev/null 2>&1; then \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq libllvm19; \
	else echo "warning: install LLVM >= 16 (e.g. libllvm19) for Mitsuba's fast CPU backend" >&2; fi

# Optional: what the report tests drive where installed (headless Chromium for the page, pdflatex for the tables);
# without them those tests skip. CI installs them; a failed install only means the skips.
report-deps:
	@if command -v chromium >/dev/null 2>&1 && command -v pdflatex >/dev/null 2>&1; then echo "chromium and pdflatex present"; \
	elif command -v apt-get >/dev/null 2>&1; then \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends \
	    chromium texlive-latex-base texlive-latex-recommended || echo "warning: chromium/texlive not installed: the page and LaTeX tests will skip" >&2; \
	else echo "warning: no apt-get: the page and LaTeX tests will skip" >&2; fi

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

setup: system-deps $(VENV)/.installed

# the editable install, redone only when pyproject.toml (dependencies, entry points) changes
$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/pip install -q -e '.[test,train]'
	touch $@

demo: setup
	$(BIN)/gcdata render --samples $(OUT)/assets $(OUT)/render
	$(BIN)/gcdata simulate $(OUT)/render $(OUT)/pairs
	$(BIN)/gcdata preview $(OUT)/pairs/tshirt --out $(OUT)/preview_tshirt.png
	$(BIN)/gceval run --method ours --out $(OUT)/results

# A second Python environment for the `command` method's test (tests/test_foreign.py): made once, reused.
method-env: setup
	PY=$(PY) tests/make_method_env.sh $(VENV) build/method-venv

test: setup method-env
	$(BIN)/python -m pytest -q

# The slow set (~8 min: the simulator's goals at 512 px on every shared asset, the wheel in a fresh venv, every
# README block in order, and the heaviest end-to-end checks: random kills of a render, the similarity alignment,
# gceval on Ray, plug-ins from outside, a moved render folder, a protocol file's runs end to end, the entry-point
# method's ablation options), left out of `make test` to keep it under 10 minutes on a busy machine
test-slow: setup
	$(BIN)/python -m pytest -q -m slow

# The metric tests under two OpenBLAS kernels (numpy's OpenBLAS picks its kernels per CPU, so CI's CPU decides which
# one the plain run gets): the exact contracts (LPIPS of an image with itself 0, PSNR inf) must hold on each, and the
# tolerances must absorb the rest. Any x86-64 with AVX2 runs both; elsewhere the target says so and does nothing.
METRIC_TESTS := tests/test_metrics_image.py tests/test_cli_metrics.py tests/test_metrics_chamfer.py tests/test_cvcs.py
BLAS_KERNELS := Haswell Sandybridge
# ruff (configured in pyproject.toml): pyflakes and pycodestyle's error classes over the whole tree
lint: setup
	$(BIN)/ruff check .

typecheck: setup
	$(BIN)/mypy

test-blas: setup
	@if [ "$$(uname -m)" != x86_64 ]; then echo "test-blas: not an x86-64 machine, skipped"; exit 0; fi; \
	for k in $(BLAS_KERNELS); do \
	  OPENBLAS_CORETYPE=$$k $(BIN)/python .ci/blas_kernel.py $$k \
	    && OPENBLAS_CORETYPE=$$k $(BIN)/python -m pytest -q $(METRIC_TESTS) || exit 1; \
	done

# The package as a user installs it: the wheel with its declared dependencies in a fresh venv, run from elsewhere.
WHEEL_CHECK_USDZ ?= $(abspath $(CURDIR)/../shared/assets/garments_usd/male_casualsuit03.usdz)
wheel-check: setup
	rm -rf build/wheel-check && mkdir -p build/wheel-check
	$(BIN)/pip wheel -q --no-deps --no-build-isolation -w build/wheel-check/dist .
	$(PY) -m venv build/wheel-check/venv
	build/wheel-check/venv/bin/pip install -q build/wheel-check/dist/*.whl
	build/wheel-check/venv/bin/pip check
	cd build/wheel-check && venv/bin/gcdata render --samples assets render --resolution 64 --spp 4 --quiet \
	  && venv/bin/gcdata simulate render pairs --quiet \
	  && venv/bin/gceval image-metrics render/tshirt/rgb/zigzag_000.png render/tshirt_glb/rgb/zigzag_000.png \
	  && venv/bin/gceval run --method ours --resolution 64 --spp 4 --poisson-depth 6 --random-views 1 --quiet \
	  && venv/bin/gceval run --method ours --completer learned --resolution 64 --spp 4 --poisson-depth 6 \
	     --random-views 1 --quiet
	@# usd-core is the `usd` extra, not installed here: a USDZ asset fails alone, in one line naming the extra
	@if [ -f "$(WHEEL_CHECK_USDZ)" ]; then \
	  cd build/wheel-check && ! venv/bin/gcdata render "$(WHEEL_CHECK_USDZ)" usd-render --quiet >usd.log 2>&1 \
	    && ! grep -q Traceback usd.log && grep "FAILED.*garmentcrafter-toolkit\[usd\]" usd.log \
	    || { cat usd.log; echo "wheel-check: a USDZ asset without usd-core did not fail naming the extra"; exit 1; }; \
	else echo "wheel-check: $(WHEEL_CHECK_USDZ) missing; USD-without-usd-core check skipped"; fi
	@echo "wheel-check: OK"

bench: setup
	$(BIN)/python benchmarks/render_speed.py
	$(BIN)/python benchmarks/metrics_speed.py
	$(BIN)/python benchmarks/simulate_speed.py

# nerfstudio's own data loaders in a venv of their own (never a dependency): tests/test_export.py then checks a render
# folder with them (benchmarks/nerfstudio_check.py); without the venv that test skips
nerfstudio-venv:
	bash benchmarks/peers/setup_nerfstudio.sh

# configs/: each config's defaults written out from its dataclass (run after changing a key; a test checks it)
configs: setup
	$(BIN)/python scripts/write_configs.py

clean:
	rm -rf $(OUT) .pytest_cache
