//! The action script format: a fixed list of ego actions, one step each, for the scripted ego
//! (`rulesim run --planner script:PATH`), so that labels and rules can be tested on exact
//! trajectories.
//!
//! A plain text file, one entry per line; `#` starts a comment; blank lines are ignored:
//!
//! ```text
//! # accelerate for one second, then keep the speed for 20 steps, then hand over to IDM
//! keep_+1 x5
//! keep_0 x20
//! raw 0.5 -0.01          # a raw control: acceleration (m/s²) and steering angle (rad)
//! gap_keeping x100
//! ```
//!
//! An entry is a macro action name (`keep_0`, `keep_+1`, `keep_-2`, `keep_-8`, `change_left`,
//! `change_right`, `gap_keeping`) or `raw ACCEL STEER` (finite numbers), optionally followed
//! by `xN` (N >= 1) to repeat it N times. The script is played from tick 0; a planner that runs
//! out of script fails (the episode ends as aborted), so a script must cover the episode it is
//! meant for.

use crate::action::{EgoAction, MacroAction};
use crate::source::{FormatError, LineCol, SourceText};

/// A parsed action script.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionScript {
    /// One action per tick, expanded (`xN` repeated N times).
    pub actions: Vec<EgoAction>,
}

/// The most steps a script may expand to (a safety cap against `x999999999` typos).
pub const MAX_SCRIPT_STEPS: usize = 1_000_000;

fn err(src: &SourceText, line: usize, col: usize, msg: impl Into<String>) -> FormatError {
    FormatError {
        file: src.name.clone(),
        at: Some(LineCol { line, col }),
        message: msg.into(),
    }
}

impl ActionScript {
    /// Parses a script.
    pub fn parse(src: &SourceText) -> Result<ActionScript, FormatError> {
        let mut actions = Vec::new();
        for (ln, full) in src.text.lines().enumerate() {
            let line = ln + 1;
            let body = full.split('#').next().unwrap_or("");
            // tokens with their 1-based character columns
            let mut toks: Vec<(usize, &str)> = Vec::new();
            let mut start = None;
            for (ci, (bi, ch)) in body.char_indices().enumerate() {
                if ch.is_whitespace() {
                    if let Some((sc, sb)) = start.take() {
                        toks.push((sc, &body[sb..bi]));
                    }
                } else if start.is_none() {
                    start = Some((ci + 1, bi));
                }
            }
            if let Some((sc, sb)) = start {
                toks.push((sc, &body[sb..]));
            }
            let Some(&(c0, first)) = toks.first() else {
                continue;
            };
            let (action, rest) = if first == "raw" {
                let num = |i: usize, what: &str| -> Result<f64, FormatError> {
                    let Some(&(c, t)) = toks.get(i) else {
                        return Err(err(
                            src,
                            line,
                            body.chars().count() + 1,
                            format!("raw needs {what} (a finite number)"),
                        ));
                    };
                    match t.parse::<f64>() {
                        Ok(x) if x.is_finite() => Ok(x),
                        _ => Err(err(
                            src,
                            line,
                            c,
                            format!("expected {what} as a finite number, found '{t}'"),
                        )),
                    }
                };
                let accel = num(1, "an acceleration in m/s²")?;
                let steer = num(2, "a steering angle in rad")?;
                (EgoAction::Raw { accel, steer }, &toks[3..])
            } else {
                let m = first
                    .parse::<MacroAction>()
                    .map_err(|e| err(src, line, c0, format!("{e} or raw ACCEL STEER")))?;
                (EgoAction::Macro(m), &toks[1..])
            };
            let times = match rest {
                [] => 1,
                [(c, t)] => match t.strip_prefix('x').map(str::parse::<usize>) {
                    Some(Ok(n)) if n >= 1 => n,
                    _ => {
                        return Err(err(
                            src,
                            line,
                            *c,
                            format!("expected a repeat count xN with N >= 1, found '{t}'"),
                        ));
                    }
                },
                [_, (c, t), ..] => {
                    return Err(err(
                        src,
                        line,
                        *c,
                        format!("unexpected '{t}' after the repeat count"),
                    ));
                }
            };
            if actions.len() + times > MAX_SCRIPT_STEPS {
                return Err(err(
                    src,
                    line,
                    c0,
                    format!("the script expands to more than {MAX_SCRIPT_STEPS} steps"),
                ));
            }
            actions.extend(std::iter::repeat_n(action, times));
        }
        if actions.is_empty() {
            return Err(FormatError::at_span(
                src,
                None,
                "the script holds no action (one per line: a macro action name or raw ACCEL STEER, optional xN)",
            ));
        }
        Ok(ActionScript { actions })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> Result<ActionScript, FormatError> {
        ActionScript::parse(&SourceText::new("s.txt", t))
    }

    #[test]
    fn expands_repeats_and_raw() {
        let s = parse("# c\nkeep_+1 x2\n\n  raw 0.5 -0.01 # x\ngap_keeping\n").unwrap();
        assert_eq!(
            s.actions,
            vec![
                EgoAction::Macro(MacroAction::KeepAccel1),
                EgoAction::Macro(MacroAction::KeepAccel1),
                EgoAction::Raw {
                    accel: 0.5,
                    steer: -0.01
                },
                EgoAction::Macro(MacroAction::GapKeeping),
            ]
        );
    }

    #[test]
    fn errors_have_line_and_column() {
        let e = parse("keep_0\n  keep_3 x2\n").unwrap_err().to_string();
        assert!(
            e.starts_with("s.txt:2:3: unknown macro action 'keep_3'"),
            "{e}"
        );
        let e = parse("keep_0 x0\n").unwrap_err().to_string();
        assert!(e.starts_with("s.txt:1:8: expected a repeat count"), "{e}");
        let e = parse("raw 1.0 NaN\n").unwrap_err().to_string();
        assert!(e.starts_with("s.txt:1:9: expected a steering angle"), "{e}");
        let e = parse("raw 1.0\n").unwrap_err().to_string();
        assert!(
            e.starts_with("s.txt:1:8: raw needs a steering angle"),
            "{e}"
        );
        let e = parse("keep_0 x2 x3\n").unwrap_err().to_string();
        assert!(e.starts_with("s.txt:1:11: unexpected 'x3'"), "{e}");
        let e = parse("# only a comment\n").unwrap_err().to_string();
        assert!(e.contains("holds no action"), "{e}");
        let e = parse("keep_0 x2000000\n").unwrap_err().to_string();
        assert!(e.contains("more than"), "{e}");
    }
}
