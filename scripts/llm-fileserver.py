#!/usr/bin/env python3
"""An OpenAI-compatible `chat/completions` endpoint on 127.0.0.1 whose replies are files, so a model
(or a person) that can only read and write files can be the LLM of a real `stride run`.

Usage: scripts/llm-fileserver.py PORT DIR [--wait-s S]

Request n is written to DIR/<n>.prompt.md (every message, role by role, and the path to answer in);
the HTTP request is held open until DIR/<n>.reply.md exists, is not blank and ends with a newline
(write it elsewhere, then rename it into place), and that text is the reply. Usage is counted as
characters / 4. After S seconds without a reply (default 2700) the request gets a 504, which stride
retries or reports like any server error. Numbering continues after the prompts already in DIR, so a
resumed run never overwrites an answered prompt. The protocol for honest measurements with it is in
the README, "STRIDE against Eureka with a real LLM"; bench/real-llm/BRIEF.md is what each answering
model was told."""
import json
import os
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


def main():
    args = sys.argv[1:]
    wait_s = 2700.0
    if "--wait-s" in args:
        i = args.index("--wait-s")
        wait_s = float(args[i + 1])
        del args[i : i + 2]
    if len(args) != 2:
        sys.exit(__doc__)
    port, folder = int(args[0]), args[1]
    os.makedirs(folder, exist_ok=True)
    lock = threading.Lock()
    taken = [sum(1 for f in os.listdir(folder) if f.endswith(".prompt.md"))]

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *_):
            pass

        def do_POST(self):
            try:
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                messages = body["messages"]
            except (KeyError, ValueError, TypeError):
                self.send_error(400, "expected a JSON chat/completions request with messages")
                return
            with lock:
                taken[0] += 1
                n = taken[0]
            reply_path = os.path.join(folder, f"{n:03d}.reply.md")
            prompt = "".join(f"=== {m['role']} ===\n{str(m['content']).rstrip()}\n\n" for m in messages)
            prompt += f"=== write your full answer into {reply_path} ===\n"
            with open(os.path.join(folder, f"{n:03d}.prompt.md"), "w") as f:
                f.write(prompt)
            deadline = time.monotonic() + wait_s
            answer = None
            while time.monotonic() < deadline:
                if os.path.exists(reply_path):
                    text = open(reply_path).read()
                    if text.strip() and text.endswith("\n"):
                        answer = text
                        break
                time.sleep(1)
            if answer is None:
                self.send_error(504, f"no reply in {reply_path} after {wait_s:.0f} s")
                return
            out = {
                "id": f"file-{n}",
                "object": "chat.completion",
                "model": body.get("model", "file"),
                "choices": [
                    {"index": 0, "message": {"role": "assistant", "content": answer}, "finish_reason": "stop"}
                ],
                "usage": {
                    "prompt_tokens": len(prompt) // 4,
                    "completion_tokens": len(answer) // 4,
                    "total_tokens": (len(prompt) + len(answer)) // 4,
                },
            }
            data = json.dumps(out).encode()
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

    ThreadingHTTPServer(("127.0.0.1", port), Handler).serve_forever()


if __name__ == "__main__":
    main()
