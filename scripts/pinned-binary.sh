# Sourced by the scripts that train long runs in the background (reproduction-grid.sh,
# suite-long-run.sh): the binary they train with, built once from a pinned commit outside the
# work tree so that other work goes on beside it.
#
#   pinned_binary HERE TAG COMMIT ROOT FEATURES
#
# builds COMMIT (TAG's commit where this checkout HERE has the tag) of HERE into ROOT: its
# checkout in ROOT/src, its build in ROOT/target, the binary in ROOT/bin/iterdiayn-gpu with
# MuJoCo's library beside it, where the binary's run path looks first. Does nothing once the
# binary is there.
pinned_binary() {
    local here="$1" tag="$2" commit="$3" root="$4" features="$5"
    git -C "$here" rev-parse --quiet --verify "$tag^{commit}" >/dev/null && commit="$(git -C "$here" rev-parse "$tag^{commit}")"
    mkdir -p "$root"
    # Runs of one tag started together wait for one build rather than race in one checkout.
    local lock
    exec {lock}>"$root/.build.lock"
    flock "$lock"
    if [ -x "$root/bin/iterdiayn-gpu" ]; then
        exec {lock}>&-
        return 0
    fi
    if [ ! -d "$root/src/.git" ]; then
        git clone --quiet "$here" "$root/src"
        git -C "$root/src" checkout --quiet "$commit"
    fi
    (
        cd "$root/src"
        # Reuse this checkout's downloads where it has them.
        [ -d .mujoco ] || { [ -d "$here/.mujoco" ] && cp -r "$here/.mujoco" .; } || true
        bash scripts/setup-mujoco.sh
        if [[ "$features" == *box2d* ]]; then
            [ -d .box2d ] || { [ -d "$here/.box2d" ] && cp -r "$here/.box2d" .; } || true
            bash scripts/setup-box2d.sh
        fi
        MUJOCO_DYNAMIC_LINK_DIR="$root/src/.mujoco/lib" CARGO_TARGET_DIR="$root/target" \
            nice -n 19 cargo build --release --features "$features"
    )
    mkdir -p "$root/bin"
    cp "$root/target/release/iterdiayn-gpu" "$root/bin/iterdiayn-gpu"
    cp "$root/src/.mujoco/lib/"libmujoco.so* "$root/bin/"
    exec {lock}>&-
}

# Where the kernel groups processes by session for scheduling (autogroup: these machines, most
# desktops), `nice` orders processes only within one session, and a job started with setsid
# shares the processor equally with a build in another session (measured: CI's clippy stage took
# 348 s beside two runs at nice 19, 91 s alone). Lowering the session's group too makes the job
# yield to other work. Without autogroup there is nothing to lower, and nice alone does it.
# Only where the script leads a session of its own (started with setsid, as each script's header
# shows): the group is the whole session's, and lowering the session of the terminal or tool that
# ran the script by hand would slow all that is run there after it (a CI run started from it took
# twice its time).
lower_session_priority() {
    [ "$(ps -o sid= -p $$ | tr -d ' ')" = "$$" ] || return 0
    if [ -w /proc/self/autogroup ]; then
        echo 19 >/proc/self/autogroup 2>/dev/null || true
    fi
}
