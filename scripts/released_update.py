#!/usr/bin/env python3
"""A transcription of the authors' released HAVE update, in PyTorch, for mmrl's `released` preset.

Written here from reading the released code (Yara-HYR/HAVE at ca4fe73): agent/deepmdp_agent.py's
`DeepMDPAgent.update_critic`, `update_transition_reward_model_pixelCat`, `update_actor_and_alpha`
and `update` (its soft updates), transition_model.py's deterministic model, fusion.py (the LVE
mixer), refusion.py (H) and train_testm.py's loop (each update is passed the env step). None of
its code is copied; the networks are written as plain functions of named tensors so that they
read mmrl's parameters (burn's layout: a Linear's weight is [in, out]).

What the released code does, as transcribed here:
- The critic loss is MSE(Q1_f, y) + MSE(Q2_f, y) with Q_f = H([Q_g, W([Q_1..Q_d]; f^g)]; f^g) and
  y = H'([y_g, W'([y_1..y_d]; f'^g)]; f'^g), y_b = r + gamma * not_done * (min twin Q'_b - alpha
  log pi(a'|s')) per branch, one a' ~ pi(s'). The critic optimiser holds the encoders, every Q
  head and the LVE mixer W (`critic_params`); H is in no optimiser.
- Then the auxiliary losses on a fresh encoder pass: per-modality deterministic transition models
  (0.5 mean squared error to the detached next latents), the reward model (MSE to r) and, where
  the released code references an undefined `transition_model_con`, the global transition model
  that mmrl supplies (the one fix of the preset). One encoder optimiser (its own Adam state) and
  one optimiser for the aux models step.
- When step % actor_update_freq == 0: the actor and temperature on the detached trunk features
  (the actor's own heads; Q_f from the critic without stepping it).
- When step % critic_target_update_freq == 0: the global Q heads move toward the online ones at
  critic_tau, the encoders (trunks and heads) at encoder_tau, W' and H' at encoder_tau; the
  per-modality target heads never move.
`step` is the released loop's 0-based env step (mmrl's 1-based step minus one).

Run after `cargo test --release --test released_transcription -- --ignored write_inputs`:

    pip install torch numpy
    python3 scripts/released_update.py   # writes tests/data/released_update.json

It computes in float64 from mmrl's float32 inputs; tests/released_transcription.rs compares.
"""
import hashlib
import json
import math
from pathlib import Path

import torch
import torch.nn.functional as F

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
INPUTS = DATA / "released_update_inputs.json"
OUTPUT = DATA / "released_update.json"


def main():
    text = INPUTS.read_text()
    inputs = json.loads(text)
    torch.set_default_dtype(torch.float64)
    sac = inputs["sac"]
    # The preset's values this transcription assumes (the released code's).
    assert sac["actor_update_every"] == 2 and sac["target_update_every"] == 2, sac
    assert sac["critic_target"] == "mixed-targets" and sac["schedule"] == "paper", sac
    assert sac.get("train_refusion") is False and sac.get("update_local_targets") is False, sac
    assert sac.get("value_mixer_tau", "encoder") == "encoder", sac  # the default, written only when `critic`

    P = {name: torch.tensor(values).reshape(shape) for name, (shape, values) in inputs["params"].items()}
    names = inputs["modalities"]
    gamma, critic_tau, encoder_tau = sac["discount"], sac["critic_tau"], sac["encoder_tau"]
    lo, hi = sac["log_std_min"], sac["log_std_max"]
    adam = sac["adam"]
    betas, eps = (adam["beta1"], adam["beta2"]), adam["epsilon"]

    def trainable(prefixes, exclude=()):
        out = [n for n in P if any(n.startswith(p) for p in prefixes) and not any(n.startswith(e) for e in exclude)]
        for n in out:
            P[n].requires_grad_(True)
        return out

    # The released optimisers, each over its own parameters (mmrl's names).
    critic_names = trainable([f"critic.encoder.{m}." for m in names] + ["critic.value."], exclude=["critic.value.hyper."])
    encoder_names = [f"critic.encoder.{m}." for m in names]
    encoder_names = [n for n in P if any(n.startswith(p) for p in encoder_names)]
    aux_names = trainable(["aux."])
    actor_names = trainable([f"actor.head.{m}." for m in names] + ["actor.policy."])
    alpha_names = trainable(["alpha."])

    def adam_over(params, lr):
        return torch.optim.Adam([P[n] for n in params], lr=lr, betas=betas, eps=eps)

    critic_opt = adam_over(critic_names, sac["critic_lr"])
    encoder_opt = adam_over(encoder_names, sac["encoder_lr"])
    decoder_opt = adam_over(aux_names, sac["aux_lr"])
    actor_opt = adam_over(actor_names, sac["actor_lr"])
    alpha_opt = adam_over(alpha_names, sac["alpha_lr"])

    def lin(x, p):
        return x @ P[p + ".weight"] + P[p + ".bias"]

    def mlp(x, p):
        i = 0
        while f"{p}.layers.{i + 1}.weight" in P:
            x = F.relu(lin(x, f"{p}.layers.{i}"))
            i += 1
        return lin(x, f"{p}.layers.{i}")

    def norm(x, p):
        return F.layer_norm(x, x.shape[-1:], P[p + ".gamma"], P[p + ".beta"], eps=1e-5)

    def trunk(net, m, x):  # the `mlp` encoder's trunk: one Linear + ReLU
        return F.relu(lin(x, f"{net}.encoder.{m}.trunk.0"))

    def head(p, h):  # FC -> LayerNorm
        return norm(lin(h, p + ".fc"), p + ".norm")

    def encode(net, obs):
        hs = [trunk(net, m, o) for m, o in zip(names, obs)]
        zs = [head(f"{net}.encoder.{m}.head", h) for m, h in zip(names, hs)]
        return hs, zs, torch.cat(zs, 1)

    def policy(fg, noise):
        out = mlp(fg, "actor.policy.trunk")
        a = out.shape[1] // 2
        mu, log_std = out[:, :a], out[:, a:]
        log_std = lo + 0.5 * (hi - lo) * (torch.tanh(log_std) + 1)
        pre = mu + noise * log_std.exp()
        log_pi = (-0.5 * noise.pow(2) - log_std).sum(-1, keepdim=True) - 0.5 * math.log(2 * math.pi) * a
        pi = torch.tanh(pre)
        log_pi = log_pi - torch.log(F.relu(1 - pi.pow(2)) + 1e-6).sum(-1, keepdim=True)
        return pi, log_pi

    def actor_state(hs):
        return torch.cat([head(f"actor.head.{m}", h.detach()) for m, h in zip(names, hs)], 1)

    def twin(p, feat, action):
        x = torch.cat([feat, action], 1)
        return mlp(x, p + ".q1"), mlp(x, p + ".q2")

    def lve(p, fg, zs, qs):  # fusion.py: attention weights from f^g and the (no-grad) latents
        query = mlp(fg, p + ".query")
        embed = query.shape[1]
        logits = torch.cat([(query * lin(z.detach(), p + ".key")).sum(-1, keepdim=True) for z in zs], 1) / math.sqrt(embed)
        w = torch.softmax(logits, 1)
        return (w * torch.cat(qs, 1)).sum(-1, keepdim=True) + mlp(fg, p + ".bias")

    def refuse(p, fg, q_g, q_l):  # refusion.py: H([Q_g, Q_l]; f^g), no abs()
        b = fg.shape[0]
        w1 = mlp(fg, p + ".w1").view(b, 2, -1)
        b1 = lin(fg, p + ".b1").view(b, 1, -1)
        hidden = F.elu(torch.bmm(torch.stack([q_g, q_l], 2), w1) + b1)
        w2 = mlp(fg, p + ".w2").view(b, -1, 1)
        v = mlp(fg, p + ".value").view(b, 1, 1)
        return (torch.bmm(hidden, w2) + v).view(b, 1)

    def soft_update(prefix, tau):
        with torch.no_grad():
            for n in P:
                if n.startswith("target." + prefix):
                    P[n].copy_(tau * P["critic." + n[len("target."):]] + (1 - tau) * P[n])

    noise = torch.tensor(inputs["noise"])
    cursor = [0]

    def draw(shape):
        n = shape[0] * shape[1]
        out = noise[cursor[0]:cursor[0] + n].reshape(shape)
        cursor[0] += n
        return out

    losses, params_after = [], {}
    for i, (step1, batch) in enumerate(zip(inputs["steps"], inputs["batches"])):
        step = step1 - 1  # the released loop's 0-based step
        b = len(batch["rewards"])
        obs = [torch.tensor(o).reshape(b, -1) for o in batch["obs"]]
        next_obs = [torch.tensor(o).reshape(b, -1) for o in batch["next_obs"]]
        action = torch.tensor(batch["actions"]).reshape(b, -1)
        reward = torch.tensor(batch["rewards"]).reshape(b, 1)
        not_done = torch.tensor(batch["not_terminated"]).reshape(b, 1)
        alpha = P["alpha.value"].exp().detach()
        record = {}

        # update_critic
        with torch.no_grad():
            next_hs = [trunk("critic", m, o) for m, o in zip(names, next_obs)]
            next_pi, next_log_pi = policy(actor_state(next_hs), draw((b, action.shape[1])))
            _, tz, tfg = encode("target", next_obs)

            def td(q1, q2):
                return reward + not_done * gamma * (torch.min(q1, q2) - alpha * next_log_pi)

            y_g = td(*twin("target.value.global", tfg, next_pi))
            y_locals = [td(*twin(f"target.value.local.heads.heads.{k}", z, next_pi)) for k, z in enumerate(tz)]
            y = refuse("target.value.hyper", tfg, y_g, lve("target.value.local.mixer", tfg, tz, y_locals))
        _, zs, fg = encode("critic", obs)
        g1, g2 = twin("critic.value.global", fg, action)
        locals_ = [twin(f"critic.value.local.heads.heads.{k}", z, action) for k, z in enumerate(zs)]
        q1 = refuse("critic.value.hyper", fg, g1, lve("critic.value.local.mixer", fg, zs, [q[0] for q in locals_]))
        q2 = refuse("critic.value.hyper", fg, g2, lve("critic.value.local.mixer", fg, zs, [q[1] for q in locals_]))
        critic_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        critic_opt.zero_grad()
        critic_loss.backward()
        critic_opt.step()
        record["losses/qf_loss"] = critic_loss.item()

        # update_transition_reward_model_pixelCat (with the global transition model supplied)
        _, zs, fg = encode("critic", obs)
        _, nz, nfg = encode("critic", next_obs)
        total = 0
        for m, z, z_next in zip(names, zs, nz):
            pred = mlp_aux(P, f"aux.transition.{m}", torch.cat([z, action], 1), norm, lin)
            loss = torch.mean(0.5 * (pred - z_next.detach()).pow(2))
            record[f"losses/aux_transition_{m}"] = loss.item()
            total = total + loss
        pred = mlp_aux(P, "aux.transition.global", torch.cat([fg, action], 1), norm, lin)
        loss = torch.mean(0.5 * (pred - nfg.detach()).pow(2))
        record["losses/aux_transition_global"] = loss.item()
        total = total + loss
        loss = F.mse_loss(mlp_aux(P, "aux.reward", torch.cat([fg, action], 1), norm, lin), reward)
        record["losses/aux_reward"] = loss.item()
        total = total + loss
        encoder_opt.zero_grad()
        decoder_opt.zero_grad()
        total.backward()
        encoder_opt.step()
        decoder_opt.step()

        # update_actor_and_alpha
        if step % sac["actor_update_every"] == 0:
            hs, zs, fg = encode("critic", obs)
            pi, log_pi = policy(actor_state(hs), draw((b, action.shape[1])))
            # detach_encoder=True: the critic's features carry no gradient into anything stepped here.
            zs, fg = [z.detach() for z in zs], fg.detach()
            g1, g2 = twin("critic.value.global", fg, pi)
            locals_ = [twin(f"critic.value.local.heads.heads.{k}", z, pi) for k, z in enumerate(zs)]
            f1 = refuse("critic.value.hyper", fg, g1, lve("critic.value.local.mixer", fg, zs, [q[0] for q in locals_]))
            f2 = refuse("critic.value.hyper", fg, g2, lve("critic.value.local.mixer", fg, zs, [q[1] for q in locals_]))
            actor_loss = (alpha * log_pi - torch.min(f1, f2)).mean()
            actor_opt.zero_grad()
            actor_loss.backward()
            actor_opt.step()
            record["losses/actor_loss"] = actor_loss.item()
            target_entropy = -action.shape[1]
            alpha_opt.zero_grad()
            alpha_loss = (P["alpha.value"].exp() * (-log_pi - target_entropy).detach()).mean()
            alpha_loss.backward()
            alpha_opt.step()
            record["losses/alpha_loss"] = alpha_loss.item()
        record["losses/alpha"] = P["alpha.value"].exp().item()

        # update: the soft updates
        if step % sac["target_update_every"] == 0:
            soft_update("value.global.", critic_tau)
            for m in names:
                soft_update(f"encoder.{m}.", encoder_tau)
            soft_update("value.local.mixer.", encoder_tau)
            soft_update("value.hyper.", encoder_tau)

        losses.append(record)
        if i in inputs["checked"]:
            params_after[str(i)] = {n: P[n].detach().flatten().tolist() for n in sorted(P)}

    assert cursor[0] <= len(noise), "more noise drawn than recorded"
    out = {
        "inputs_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "torch": torch.__version__,
        "losses": losses,
        "params_after": params_after,
    }
    OUTPUT.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {OUTPUT} ({len(losses)} updates, torch {torch.__version__})")


def mlp_aux(P, p, x, norm, lin):
    """transition_model.py's deterministic model (and the reward decoder): fc -> LayerNorm -> ReLU -> fc."""
    return lin(torch.relu(norm(lin(x, p + ".fc1"), p + ".norm")), p + ".fc2")


if __name__ == "__main__":
    main()
