# sslrl - one Makefile for the library, the server, the tools and the tests.
#
#   make            build libsslrl.a, libsslrl.so, sslrl-server and the tools
#   make test       unit + server tests, then the same tests under ASan + UBSan
#   make demo       the main job: sslrl-server on the shipped weights against a
#                   simulated DMM (in a private network namespace)
#   make deps       install the Debian packages the build needs (as root)
#
# Every target that compiles first makes sure the Debian packages are there.

DEBIAN_PACKAGES := build-essential pkg-config libode-dev liblcm-dev liblcm-bin \
                   libglib2.0-dev libeigen3-dev libcmocka-dev iproute2 util-linux \
                   python3 python3-matplotlib

CC      ?= cc
CXX     ?= c++
OPT     ?= -O2
WARN    := -Wall -Wextra -Werror
PKGS    := ode lcm
CPPFLAGS_ALL = -Iinclude -Ibuild/lcmgen $(shell pkg-config --cflags $(PKGS) 2>/dev/null) \
               -I/usr/include/eigen3 -DdDOUBLE
CFLAGS_ALL   = -std=c11 -D_GNU_SOURCE $(OPT) -g $(WARN) -fPIC -ffp-contract=off
CXXFLAGS_ALL = -std=c++14 $(OPT) -g $(WARN) -fPIC -ffp-contract=off -DEIGEN_NO_DEBUG
LDLIBS_ALL   = $(shell pkg-config --libs $(PKGS) 2>/dev/null) -lstdc++ -lpthread -lm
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
SERVER   := $(if $(SRV_C),$(B)/bin/sslrl-server)

.PHONY: all lib tools server test test-plain test-asan demo deps clean bench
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

$(B)/libsslrl.so: $(LIB_OBJ)
	$(CXX) -shared -o $@ $^ $(EXTRA) $(LDLIBS_ALL)

$(B)/liblcmtypes.a: $(LCM_OBJ)
	@rm -f $@
	@if [ -n "$^" ]; then ar rcs $@ $^; else ar rcs $@; fi

$(B)/bin/sslrl-server: $(SRV_OBJ) $(B)/libsslrl.a $(B)/liblcmtypes.a
	@mkdir -p $(dir $@)
	$(CC) $(EXTRA) -o $@ $(SRV_OBJ) $(B)/libsslrl.a $(B)/liblcmtypes.a $(LDLIBS_ALL)

$(B)/bin/%: $(B)/tools/%.o $(TOOLSUP_OBJ) $(B)/libsslrl.a $(B)/liblcmtypes.a
	@mkdir -p $(dir $@)
	$(CC) $(EXTRA) -o $@ $< $(TOOLSUP_OBJ) $(B)/libsslrl.a $(B)/liblcmtypes.a $(LDLIBS_ALL)

$(B)/tests/%: $(B)/tests/%.o $(TESTSUP_OBJ) $(TOOLSUP_OBJ) $(B)/libsslrl.a $(B)/liblcmtypes.a
	@mkdir -p $(dir $@)
	$(CC) $(EXTRA) -o $@ $< $(TESTSUP_OBJ) $(TOOLSUP_OBJ) $(B)/libsslrl.a $(B)/liblcmtypes.a -lcmocka $(LDLIBS_ALL)

# ---- tests -------------------------------------------------------------------
# The tests run inside a private network namespace (tests/netns-run) so that
# LCM multicast on loopback never touches the host's network.
test: all
	@python3 -c 'import lcm' 2>/dev/null || python3 -m pip install --quiet lcm >/dev/null 2>&1 || \
	  echo "sslrl: could not install the lcm package from PyPI; the Python DMM test will skip"
	@$(MAKE) --no-print-directory test-plain
	@$(MAKE) --no-print-directory test-asan

test-plain:
	@tests/run-all build

test-asan:
	@$(MAKE) --no-print-directory lcmgen
	@$(MAKE) --no-print-directory build-all B=build/asan EXTRA="$(SAN)" OPT=-O1
	@ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  SSLRL_SANITIZED=1 tests/run-all build/asan

# ---- main job ------------------------------------------------------------------
demo: all
	@tools/demo build

bench: all
	@tools/bench build

clean:
	rm -rf build build-deps.log

-include $(shell find build -name '*.d' 2>/dev/null)
