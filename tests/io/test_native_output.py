"""Native libraries' output is kept off the terminal while Python's own output still reaches it
(terrell.io._native, through terrell.io.images: the public decoders use it)."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap


def test_a_thread_printing_during_a_decode_still_reaches_the_terminal(tmp_path):
    # A corrupt JPEG makes libjpeg complain on stderr while read_image decodes it; meanwhile another
    # thread (as the CLI's heartbeat does) prints its progress. The child's stderr must hold the
    # thread's lines and nothing of libjpeg's.
    script = textwrap.dedent(
        """
        import sys, threading, time
        import numpy as np, cv2
        from terrell.errors import InputError
        from terrell.io.images import read_image

        ok, data = cv2.imencode(".jpg", np.random.default_rng(1).integers(0, 256, (512, 1024, 3), dtype=np.uint8))
        broken = sys.argv[1]
        open(broken, "wb").write(data.tobytes()[: len(data) // 2])  # premature end of data
        stop = threading.Event()
        def beat():
            while not stop.is_set():
                print("beat", file=sys.stderr, flush=True)
                time.sleep(0.001)
        thread = threading.Thread(target=beat)
        thread.start()
        time.sleep(0.05)
        for _ in range(20):
            try:
                read_image(broken)
            except InputError:
                pass
        stop.set()
        thread.join()
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path / "half.jpg")], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr[-2000:]
    # Only the thread's beats (a beat printed just as a capture starts may lose its line break to
    # it, so two can share a line), and nothing of libjpeg's.
    assert result.stderr.count("beat") >= 10, result.stderr[:500]
    assert re.fullmatch(r"(beat\n?)+", result.stderr), result.stderr[:500]


def test_a_stream_taken_during_a_capture_writes_on_to_the_terminal_after_it():
    # A thread that took sys.stderr while a capture ran (the heartbeat, between a line and its end)
    # may write through it once the capture is over: the line must reach the terminal, not fail on a
    # closed stream nor vanish into a closed descriptor.
    script = textwrap.dedent(
        """
        import os, sys
        from terrell.io._native import native_output_captured
        with native_output_captured() as lines:
            held = sys.stderr
            os.write(2, b"native\\n")
        print("after", file=held, flush=True)
        print("captured:", lines, flush=True)
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stderr == "after\n"
    assert result.stdout == "captured: ['native']\n"
