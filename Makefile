# sslrl - one Makefile for the library, the server, the tools and the tests.
#
#   make            build libsslrl.a, libsslrl.so, sslrl-server and the tools
#   make test       unit + server tests, the install check, then the same tests
#                   under ASan + UBSan, the server tests under TSan, and a short
#                   fuzzing run
#   make test-tsan  the server (and its tests) under ThreadSanitizer
#   make fuzz       libFuzzer on the weights parser and on request decoding,
#                   FUZZ_SECONDS (default 600) each, from tests/fuzz/corpus/
#   make install    PREFIX=/usr/local DESTDIR= : headers, libsslrl.a, libsslrl.so
#                   (soname libsslrl.so.$(SOVERSION)), sslrl.pc, the server and the
#                   tools, the shipped weights and the .lcm files (share/sslrl/)
#   make demo       the main job: sslrl-server on the shipped Division B weights against a
#                   simulated DMM (in a private network namespace)
#   make deps       install the Debian packages the build needs (as root)
#
# Every target that compiles first makes sure the Debian packages are there.

DEBIAN_PACKAGES := build-essential pkg-config libode-dev liblcm-dev liblcm-bin \
                   libglib2.0-dev libeigen3-dev libcmocka-dev iproute2 util-linux \
                   python3 python3-matplotlib python3-venv clang libclang-rt-14-dev

# The library's version; the soname changes with SOVERSION only.
VERSION   := 0.3.0
SOVERSION := 2
PREFIX    ?= /usr/local
DESTDIR   ?=
BINDIR    ?= $(PREFIX)/bin
LIBDIR    ?= $(PREFIX)/lib
INCLUDEDIR?= $(PREFIX)/include
DATADIR   ?= $(PREFIX)/share/sslrl

# The Python packages the tests need (tests/requirements.txt) live in a
# virtual environment of Debian's python3, never in the system.
PYTHON  ?= /usr/bin/python3
VENV    := build/venv
VENV_STAMP := $(VENV)/.installed

CC      ?= cc
CXX     ?= c++
OPT     ?= -O2
WARN    := -Wall -Wextra -Werror
PKGS    := ode lcm
CPPFLAGS_ALL = -Iinclude -Ibuild/lcmgen -Iclient $(shell pkg-config --cflags $(PKGS) 2>/dev/null) \
               -I/usr/include/eigen3 -DdDOUBLE
CFLAGS_ALL   = -std=c11 -D_GNU_SOURCE $(OPT) -g $(WARN) -fPIC -ffp-contract=off
CXXFLAGS_ALL = -std=c++14 $(OPT) -g $(WARN) -fPIC -ffp-contract=off -DEIGEN_NO_DEBUG
LDLIBS_ALL   = $(shell pkg-config --libs $(PKGS) 2>/dev/null) -lstdc++ -lpthread -lm
# The library itself needs ODE only (LCM is the server's and the tools').
LIB_LDLIBS   = $(shell pkg-config --libs ode 2>/dev/null) -lstdc++ -lpthread -lm
LCMGEN  ?= /usr/bin/lcm-gen
SAN          := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all

# B is the build directory: build/ normally, build/asan/ for the sanitizer pass.
B ?= build
EXTRA ?=

LIB_C    := $(wildcard lib/*.c)
LIB_CXX  := $(wildcard lib/*.cpp)
LCM_DEFS := $(wildcard lcm/*.lcm)
SRV_C    := $(wildcard server/*.c)
TOOL_C   := $(wildcard tools/sslrl-*.c)
TOOLSUP_C:= $(filter-out $(TOOL_C),$(wildcard tools/*.c))
CLIENT_C := $(wildcard client/*.c)
TEST_C   := $(wildcard tests/test_*.c)
TESTSUP_C:= $(wildcard tests/support_*.c)

LIB_OBJ  := $(LIB_C:%.c=$(B)/%.o) $(LIB_CXX:%.cpp=$(B)/%.o)
LCM_GEN_STAMP := build/lcmgen/.stamp
LCM_OBJ  = $(patsubst %.c,$(B)/%.o,$(wildcard build/lcmgen/*.c))
SRV_OBJ  := $(SRV_C:%.c=$(B)/%.o)
TOOLS    := $(TOOL_C:tools/%.c=$(B)/bin/%)
TESTS    := $(TEST_C:tests/%.c=$(B)/tests/%)
TESTSUP_OBJ := $(TESTSUP_C:%.c=$(B)/%.o)
TOOLSUP_OBJ := $(TOOLSUP_C:%.c=$(B)/%.o)
CLIENT_OBJ  := $(CLIENT_C:%.c=$(B)/%.o)
SERVER   := $(if $(SRV_C),$(B)/bin/sslrl-server)

.PHONY: all lib tools server test test-plain test-asan test-install test-tsan fuzz fuzz-build \
        demo deps clean bench venv install
.DEFAULT_GOAL := all

all: deps-check
	@$(MAKE) --no-print-directory lcmgen
	@$(MAKE) --no-print-directory build-all

build-all: $(B)/libsslrl.a $(B)/libsslrl.so $(SERVER) $(TOOLS) $(TESTS)

# ---- Debian packages -------------------------------------------------------
deps-check:
	@missing=""; for p in $(DEBIAN_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "sslrl: installing Debian packages:$$missing"; \
	  if [ "$$(id -u)" != 0 ]; then echo "sslrl: not root; run: sudo apt-get install$$missing" >&2; exit 1; fi; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing) >build-deps.log 2>&1 \
	    || { echo "sslrl: apt-get failed, see build-deps.log" >&2; tail -20 build-deps.log >&2; exit 1; }; \
	fi

deps: deps-check

# ---- LCM bindings ------------------------------------------------------------
lcmgen: $(LCM_GEN_STAMP)
$(LCM_GEN_STAMP): $(LCM_DEFS)
	@mkdir -p build/lcmgen
	@if [ -n "$(LCM_DEFS)" ]; then $(LCMGEN) -c --c-cpath build/lcmgen --c-hpath build/lcmgen $(LCM_DEFS); fi
	@touch $@

# ---- objects -----------------------------------------------------------------
$(B)/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS_ALL) $(CFLAGS_ALL) $(EXTRA) -MMD -MP -c $< -o $@

$(B)/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS_ALL) $(CXXFLAGS_ALL) $(EXTRA) -MMD -MP -c $< -o $@

$(B)/build/lcmgen/%.o: build/lcmgen/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS_ALL) -std=c11 $(OPT) -g -fPIC -w $(EXTRA) -c $< -o $@

$(B)/libsslrl.a: $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

# Only the names the public headers declare are exported (an anonymous
# version script made from include/sslrl/*.h, so the dynamic symbol table
# holds nothing else); internal sslrl__* helpers, the Eigen shim and Eigen's
# own template code stay local.
$(B)/sslrl.map: $(wildcard include/sslrl/*.h) Makefile
	@mkdir -p $(dir $@)
	@{ echo '{'; echo '  global:'; \
	   grep -oh 'sslrl_[a-z0-9_]*[[:space:]]*(' include/sslrl/*.h | sed 's/[[:space:]]*($$//' | \
	     grep -v '^sslrl__' | sort -u | sed 's/.*/    &;/'; \
	   echo '  local:'; echo '    *;'; echo '};'; } >$@

$(B)/libsslrl.so: $(LIB_OBJ) $(B)/sslrl.map
	$(CXX) -shared -Wl,-soname,libsslrl.so.$(SOVERSION) -Wl,--version-script=$(B)/sslrl.map \
	  -o $@ $(LIB_OBJ) $(EXTRA) $(LIB_LDLIBS)

# The LCM message types and the DMM client API over them (client/).
$(B)/liblcmtypes.a: $(LCM_OBJ) $(CLIENT_OBJ)
	@rm -f $@
	@if [ -n "$^" ]; then ar rcs $@ $^; else ar rcs $@; fi

# The server's objects but main: linked by the server and by the tests of
# its parts (tests/test_service.c).
$(B)/libsslrl_server.a: $(filter-out $(B)/server/main.o,$(SRV_OBJ))
	@rm -f $@
	ar rcs $@ $^

$(B)/bin/sslrl-server: $(B)/server/main.o $(B)/libsslrl_server.a $(B)/libsslrl.a $(B)/liblcmtypes.a
	@mkdir -p $(dir $@)
	$(CC) $(EXTRA) -o $@ $(B)/server/main.o $(B)/libsslrl_server.a $(B)/libsslrl.a $(B)/liblcmtypes.a $(LDLIBS_ALL)

$(B)/bin/%: $(B)/tools/%.o $(TOOLSUP_OBJ) $(B)/libsslrl.a $(B)/liblcmtypes.a
	@mkdir -p $(dir $@)
	$(CC) $(EXTRA) -o $@ $< $(TOOLSUP_OBJ) $(B)/libsslrl.a $(B)/liblcmtypes.a $(LDLIBS_ALL)

$(B)/tests/%: $(B)/tests/%.o $(TESTSUP_OBJ) $(TOOLSUP_OBJ) $(B)/libsslrl_server.a $(B)/libsslrl.a $(B)/liblcmtypes.a
	@mkdir -p $(dir $@)
	$(CC) $(EXTRA) -o $@ $< $(TESTSUP_OBJ) $(TOOLSUP_OBJ) $(B)/libsslrl_server.a $(B)/libsslrl.a $(B)/liblcmtypes.a -lcmocka $(LDLIBS_ALL)

# Tests may include the server's headers (and link its objects, above);
# the MLP's and the world's tests compare private fast paths with the slow,
# the lookahead's test checks the shield's private rules.
$(B)/tests/%.o: CPPFLAGS_ALL += -Iserver
$(B)/tests/test_mlp.o $(B)/tests/test_skill.o $(B)/tests/test_world.o: CPPFLAGS_ALL += -Ilib

# ---- tests -------------------------------------------------------------------
# The tests run inside a private network namespace (tests/netns-run) so that
# LCM multicast on loopback never touches the host's network.
test: all venv
	@$(MAKE) --no-print-directory test-plain
	@$(MAKE) --no-print-directory test-install
	@$(MAKE) --no-print-directory test-asan
	@$(MAKE) --no-print-directory test-tsan
	@$(MAKE) --no-print-directory fuzz FUZZ_SECONDS=$(FUZZ_TEST_SECONDS)

test-plain:
	@tests/run-all build

# make install into a temporary prefix, then a C and a C++ program built
# against it with pkg-config alone.
test-install:
	@tests/install-check

# ---- Python for the tests -----------------------------------------------------
# A virtual environment of $(PYTHON) under build/; the import is checked from
# outside the repository, whose lcm/ folder would otherwise pass for the
# package.
venv: deps-check $(VENV_STAMP)
$(VENV_STAMP): tests/requirements.txt
	@rm -rf $(VENV)
	@$(PYTHON) -m venv $(VENV)
	@$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check -r tests/requirements.txt \
	  || { echo "sslrl: pip could not install tests/requirements.txt into $(VENV)" >&2; exit 1; }
	@cd / && $(CURDIR)/$(VENV)/bin/python -c 'import lcm, sys; assert lcm.__file__ and \
	  lcm.__file__.startswith(sys.prefix), lcm.__file__; lcm.LCM' \
	  || { echo "sslrl: $(VENV) has no working lcm module" >&2; exit 1; }
	@touch $@

test-asan:
	@$(MAKE) --no-print-directory lcmgen
	@$(MAKE) --no-print-directory build-all B=build/asan EXTRA="$(SAN)" OPT=-O1
	@ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  SSLRL_SANITIZED=1 tests/run-all build/asan

# ThreadSanitizer: the server, spawned by its tests (floods, SIGHUP storms,
# reloads), the tests themselves, and the tools' episode loop with its
# receiving thread (test_play). Reports go to files (the server's stderr is
# a test's log); any report fails the pass.
TSAN := -fsanitize=thread -fno-omit-frame-pointer
TSAN_TESTS := test_server test_play
test-tsan:
	@$(MAKE) --no-print-directory lcmgen
	@$(MAKE) --no-print-directory B=build/tsan EXTRA="$(TSAN)" OPT=-O1 \
	  build/tsan/bin/sslrl-server build/tsan/bin/sslrl-echo build/tsan/bin/sslrl-latency \
	  $(TSAN_TESTS:%=build/tsan/tests/%)
	@rm -rf build/tsan/reports && mkdir -p build/tsan/reports
	@TSAN_OPTIONS="log_path=$(CURDIR)/build/tsan/reports/tsan second_deadlock_stack=1 suppressions=$(CURDIR)/tests/tsan.supp" \
	  SSLRL_SANITIZED=1 SSLRL_TSAN=1 SSLRL_BUILD=build/tsan sh -c 'ok=0; for t in $(TSAN_TESTS); do \
	    echo "== build/tsan/tests/$$t (ThreadSanitizer)"; tests/netns-run build/tsan/tests/$$t || ok=1; done; exit $$ok'
	@if ls build/tsan/reports/tsan.* >/dev/null 2>&1; then \
	  echo "ThreadSanitizer found data races:"; cat build/tsan/reports/tsan.*; exit 1; \
	else echo "ThreadSanitizer: no reports"; fi

# ---- fuzzing (libFuzzer, Debian's clang) -------------------------------------------
# The library, the LCM types and the server's request code built with clang
# and ASan + UBSan; one target per input the project parses. Each run starts
# from the committed corpus and writes what it finds to build/fuzz/.
FUZZ_B       := build/fuzz
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
FUZZ_TARGETS := weights request
FUZZ_SECONDS ?= 600
FUZZ_TEST_SECONDS ?= 5
FUZZ_BINS    := $(FUZZ_TARGETS:%=$(FUZZ_B)/fuzz_%)

fuzz-build:
	@$(MAKE) --no-print-directory lcmgen
	@$(MAKE) --no-print-directory B=$(FUZZ_B) CC=clang CXX=clang++ OPT=-O1 WARN="$(WARN) -Wno-unknown-warning-option" \
	  EXTRA="$(FUZZ_SAN) -fsanitize=fuzzer-no-link" $(FUZZ_BINS)

$(FUZZ_B)/fuzz_%: tests/fuzz/fuzz_%.c $(FUZZ_B)/libsslrl_server.a $(FUZZ_B)/libsslrl.a $(FUZZ_B)/liblcmtypes.a
	$(CC) $(CPPFLAGS_ALL) -Iserver $(CFLAGS_ALL) $(FUZZ_SAN) -fsanitize=fuzzer -c $< -o $@.o
	$(CXX) $(FUZZ_SAN) -fsanitize=fuzzer -o $@ $@.o $(FUZZ_B)/libsslrl_server.a $(FUZZ_B)/libsslrl.a \
	  $(FUZZ_B)/liblcmtypes.a $(LDLIBS_ALL)

fuzz: all fuzz-build
	@for t in $(FUZZ_TARGETS); do \
	  mkdir -p $(FUZZ_B)/corpus-$$t $(FUZZ_B)/artifacts; \
	  echo "fuzz: $$t for $(FUZZ_SECONDS) s (corpus tests/fuzz/corpus/$$t)"; \
	  ASAN_OPTIONS=detect_leaks=0 UBSAN_OPTIONS=print_stacktrace=1 nice -n 10 $(FUZZ_B)/fuzz_$$t \
	    -max_total_time=$(FUZZ_SECONDS) -timeout=30 -rss_limit_mb=2048 -print_final_stats=1 \
	    -artifact_prefix=$(FUZZ_B)/artifacts/$$t- $(FUZZ_B)/corpus-$$t tests/fuzz/corpus/$$t \
	    > $(FUZZ_B)/fuzz-$$t.log 2>&1 || { tail -60 $(FUZZ_B)/fuzz-$$t.log; \
	      echo "fuzz: $$t FAILED; the input is in $(FUZZ_B)/artifacts/"; exit 1; }; \
	  grep -E 'stat::number_of_executed_units|stat::new_units_added' $(FUZZ_B)/fuzz-$$t.log | tr '\n' ' '; echo; \
	done; echo "fuzz: $(words $(FUZZ_TARGETS)) passed, 0 failed"

# ---- main job ------------------------------------------------------------------
demo: all
	@tools/demo build

bench: all
	@tools/bench build

# ---- install --------------------------------------------------------------------
install: all
	install -d $(DESTDIR)$(INCLUDEDIR)/sslrl $(DESTDIR)$(LIBDIR)/pkgconfig $(DESTDIR)$(BINDIR) \
	  $(DESTDIR)$(DATADIR)/weights $(DESTDIR)$(DATADIR)/lcm
	install -m 0644 include/sslrl/*.h $(DESTDIR)$(INCLUDEDIR)/sslrl/
	install -m 0644 build/libsslrl.a $(DESTDIR)$(LIBDIR)/
	install -m 0755 build/libsslrl.so $(DESTDIR)$(LIBDIR)/libsslrl.so.$(VERSION)
	ln -sf libsslrl.so.$(VERSION) $(DESTDIR)$(LIBDIR)/libsslrl.so.$(SOVERSION)
	ln -sf libsslrl.so.$(SOVERSION) $(DESTDIR)$(LIBDIR)/libsslrl.so
	sed -e 's|@PREFIX@|$(PREFIX)|' -e 's|@LIBDIR@|$(LIBDIR)|' -e 's|@INCLUDEDIR@|$(INCLUDEDIR)|' \
	  -e 's|@VERSION@|$(VERSION)|' lib/sslrl.pc.in >$(DESTDIR)$(LIBDIR)/pkgconfig/sslrl.pc
	install -m 0755 $(SERVER) $(TOOLS) $(DESTDIR)$(BINDIR)/
	cd weights && find . \( -name '*.sslrlw' -o -name MANIFEST.md \) \
	  -exec install -D -m 0644 {} $(abspath $(DESTDIR)$(DATADIR))/weights/{} \;
	install -m 0644 $(LCM_DEFS) $(DESTDIR)$(DATADIR)/lcm/
	@# A system library directory: the loader's cache must learn the new soname.
	@case "$(DESTDIR)$(LIBDIR)" in /usr/lib|/usr/local/lib) ldconfig || true ;; esac

clean:
	rm -rf build build-deps.log

# Keep the objects (they are intermediate files of the link rules).
.PRECIOUS: $(B)/%.o

-include $(shell find build -name '*.d' 2>/dev/null)
