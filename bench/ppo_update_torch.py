"""PyTorch-CPU reference for `stride bench update`: the same actor-critic (ELU MLPs, state-independent
log-std), the same PPO minibatch loss (clipped surrogate, clipped value loss, entropy bonus), global
gradient clipping and Adam, timed the same way (median wall time of one minibatch update).

Not part of the build. Run:  python3 -m venv /tmp/torchenv && /tmp/torchenv/bin/pip install torch numpy
                             /tmp/torchenv/bin/python bench/ppo_update_torch.py --threads 1
"""
import argparse, json, time
import torch, torch.nn as nn


def mlp(sizes):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i + 2 < len(sizes):
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, default=4096)
    p.add_argument("--obs", type=int, default=62)
    p.add_argument("--act", type=int, default=16)
    p.add_argument("--hidden", type=int, nargs="+", default=[256, 128])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seconds", type=float, default=5.0)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    actor, critic = mlp([a.obs, *a.hidden, a.act]), mlp([a.obs, *a.hidden, 1])
    log_std = nn.Parameter(torch.full((a.act,), -0.69))
    params = list(actor.parameters()) + [log_std] + list(critic.parameters())
    opt = torch.optim.Adam(params, lr=5e-4, eps=1e-8)
    B = a.batch
    obs = torch.randn(B, a.obs)
    with torch.no_grad():
        old_mean = actor(obs) + 0.1 * torch.randn(B, a.act)
        actions = old_mean + 0.5 * torch.randn(B, a.act)
        old_logp = torch.distributions.Normal(old_mean, log_std.exp()).log_prob(actions).sum(-1)
        old_v = critic(obs).squeeze(-1)
    adv, ret = torch.randn(B), old_v + torch.randn(B)

    def update():
        mean = actor(obs)
        dist = torch.distributions.Normal(mean, log_std.exp())
        logp = dist.log_prob(actions).sum(-1)
        ratio = torch.exp(logp - old_logp)
        surr = -torch.min(ratio * adv, torch.clamp(ratio, 0.8, 1.2) * adv).mean()
        v = critic(obs).squeeze(-1)
        v_clip = old_v + torch.clamp(v - old_v, -0.2, 0.2)
        vloss = torch.max((v - ret) ** 2, (v_clip - ret) ** 2).mean()
        loss = surr + 1.0 * vloss - 0.002 * dist.entropy().sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()

    for _ in range(5):
        update()
    times, t_end = [], time.perf_counter() + a.seconds
    while time.perf_counter() < t_end or len(times) < 20:
        t0 = time.perf_counter()
        update()
        times.append(time.perf_counter() - t0)
    times.sort()
    print(json.dumps({"impl": "pytorch", "torch": torch.__version__, "threads": a.threads, "batch": B,
                      "update_ms": 1e3 * times[len(times) // 2], "updates": len(times)}))


if __name__ == "__main__":
    main()
