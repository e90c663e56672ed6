//! `Agent::critic_view` and the critic columns of `mmrl eval --trace`: per state, the final and
//! branch values and the modality weights, without changing what the evaluation does.

use mmrl::config::parse_study;
use mmrl::engine::device::cpu;
use mmrl::experiment::step_trace::StepTrace;
use mmrl::experiment::{EvalEvent, evaluate, evaluate_observed};
use mmrl::sac::Agent;
use std::collections::BTreeMap;
use std::path::Path;

mod common;
use common::tiny_pixels;

fn have_agent_and_env() -> (Agent, Box<dyn mmrl::plugin::Env>) {
    let text = tiny_pixels("kind = \"concat\"", "kind = \"have\"\nhidden = [16, 16]", "");
    let study = parse_study(Path::new("t.toml"), &text).unwrap();
    let v = &study.variants[0];
    let specs: Vec<_> = v.config.modality.iter().map(|m| m.spec()).collect();
    (Agent::new(v, 3, &cpu()).unwrap(), v.config.env.build(&specs, "default").unwrap())
}

#[test]
fn the_critic_view_names_every_branch_and_weight_and_changes_nothing() {
    let (mut agent, mut env) = have_agent_and_env();
    let plain = evaluate(&mut agent, env.as_mut(), 1, 5, 0);
    let mut views: Vec<BTreeMap<String, f64>> = Vec::new();
    let observed = evaluate_observed(&mut agent, env.as_mut(), 1, 5, 0, &mut |e| {
        if let EvalEvent::Act { agent, stacks, action, .. } = e {
            let view = agent.critic_view(stacks, action);
            assert_eq!(view, agent.critic_view(stacks, action), "a view is a pure function of its inputs");
            views.push(view);
        }
    });
    assert_eq!(plain, observed, "looking at the critic does not change the evaluation");
    assert_eq!(views.len(), 30, "one view per step of the 30-step episode");
    let keys: Vec<&str> = views[0].keys().map(String::as_str).collect();
    assert_eq!(keys, ["q", "q_events", "q_global", "q_lve", "q_rgb", "weight_events", "weight_rgb"]);
    for v in &views {
        assert!(v.values().all(|x| x.is_finite()), "{v:?}");
        assert!((v["weight_rgb"] + v["weight_events"] - 1.0).abs() < 1e-5, "a simplex: {v:?}");
    }
    let rgb: Vec<f64> = views.iter().map(|v| v["weight_rgb"]).collect();
    assert!(rgb.iter().any(|w| (w - rgb[0]).abs() > 1e-6), "state-dependent weights vary: {rgb:?}");
}

#[test]
fn the_trace_has_one_critic_column_per_view_key_after_the_info_columns() {
    let (mut agent, mut env) = have_agent_and_env();
    let mut trace = StepTrace::new();
    let mut first_view = None;
    evaluate_observed(&mut agent, env.as_mut(), 2, 5, 0, &mut |e| {
        if let (EvalEvent::Act { agent, stacks, action, .. }, None) = (e, &first_view) {
            first_view = Some(agent.critic_view(stacks, action));
        }
        trace.observe(e);
    });
    let csv = trace.to_csv();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 1 + 60, "a header and 30 rows per episode");
    let header: Vec<&str> = rows[0].split(',').collect();
    let critic: Vec<&str> = header.iter().copied().filter(|h| h.starts_with("critic_")).collect();
    assert_eq!(
        critic,
        [
            "critic_q",
            "critic_q_events",
            "critic_q_global",
            "critic_q_lve",
            "critic_q_rgb",
            "critic_weight_events",
            "critic_weight_rgb"
        ]
    );
    assert_eq!(header[header.len() - critic.len()..], critic[..], "critic columns come last");
    let first: Vec<&str> = rows[1].split(',').collect();
    let at = header.iter().position(|h| *h == "critic_weight_rgb").unwrap();
    let logged: f64 = first[at].parse().unwrap();
    assert!((logged - first_view.unwrap()["weight_rgb"]).abs() < 1e-12, "{}", rows[1]);
    // The summary covers the column: its mean is the mean of the 60 logged values.
    let column: Vec<f64> = rows[1..].iter().map(|r| r.split(',').nth(at).unwrap().parse().unwrap()).collect();
    let summary = trace.weight_summary();
    assert_eq!(summary.iter().map(|s| s.0.as_str()).collect::<Vec<_>>(), ["events", "rgb"]);
    let (_, mean, std, lo, hi) = summary[1];
    assert!((mean - column.iter().sum::<f64>() / 60.0).abs() < 1e-9, "{mean}");
    assert!(std > 0.0 && lo < mean && mean < hi, "{summary:?}");
}
