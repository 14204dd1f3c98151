//! Rule sets bound to the world's labels, and the LTL evaluators of an episode.
//!
//! A [`RuleBook`] is a rule set file compiled: every rule's automaton (`rulesim-rules`) and,
//! for every atom of it, which [`Label`] it reads and for which placeholder. The same book
//! serves the episode's evaluators ([`LtlEvaluators`]) and planners (which build letters with
//! [`RuleBook::letter`] and keep their own monitor states).
//!
//! Evaluation order per world step: after the step (and after vehicles entered or left), the
//! instances are synchronised with the current other agents (new ones start fresh, those of
//! agents that left are dropped and nothing is counted for them), then every instance reads
//! the labels of the new state. The initial state (tick 0) is not read: trace positions are
//! the states after each step, as in the reference evaluator. At the end of the episode every
//! remaining instance makes its final transit.

use std::sync::Arc;

use rulesim_rules::{CompileOptions, Formula, Rule, RuleInstances};
use rulesim_schemas::{FormatError, RuleSetFile, SourceText, ViolationEvent};

use crate::labels::{Label, LabelFrame, LabelNeeds, LabelParams};
use crate::road::Road;
use crate::world::AgentId;

/// Why a rule set could not be loaded.
#[derive(Debug, Clone, thiserror::Error)]
pub enum RuleSetError {
    /// The file is not a valid rule set file.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// A rule's formula does not parse, compile or use the labels correctly.
    #[error("{at}: rule '{rule}': {message}")]
    Rule {
        /// `file:line:col` of the problem.
        at: String,
        /// The rule's name.
        rule: String,
        /// What is wrong.
        message: String,
    },
}

/// Why a rule set cannot be used on a road.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "rule '{rule}' uses the label '{label}', but map '{map}' has no merge point (add merge_point to the map)"
)]
pub struct RoadMismatch {
    /// The rule.
    pub rule: String,
    /// The label.
    pub label: String,
    /// The map's name.
    pub map: String,
}

/// One rule bound to labels.
#[derive(Debug, Clone)]
pub struct BoundRule {
    /// The compiled rule.
    pub rule: Arc<Rule>,
    /// Rank for planners (1 = most important), if the file gives one.
    pub priority: Option<u32>,
    /// Label parameters of this rule.
    pub params: LabelParams,
    /// Instances of agents that left through an exit are kept ([`crate::labels::AgentLabels::exited`]).
    pub keep_exited: bool,
    /// Per automaton atom (letter bit order): the label and the placeholder it reads.
    atoms: Vec<(Label, Option<u32>)>,
}

impl BoundRule {
    /// The rule's name.
    pub fn name(&self) -> &str {
        self.rule.name()
    }

    /// The labels the rule reads, per letter bit.
    pub fn atoms(&self) -> &[(Label, Option<u32>)] {
        &self.atoms
    }

    /// The other agents this rule has instances for on a frame: every agent on the map, and
    /// those that left through an exit when the rule keeps them. Fills `out` (ascending id,
    /// the raw ids the rule monitors key their instances by).
    pub fn agents_of(&self, frame: &LabelFrame, out: &mut Vec<u32>) {
        out.clear();
        out.extend(
            frame
                .agents()
                .iter()
                .filter(|a| self.keep_exited || !a.exited)
                .map(|a| a.id.get()),
        );
    }
}

/// A compiled rule set.
#[derive(Debug, Clone)]
pub struct RuleBook {
    name: String,
    source: SourceText,
    rules: Vec<BoundRule>,
    needs: LabelNeeds,
}

/// Byte offset → "file:line:col" for a position inside a rule's formula (character index
/// `col0`), falling back to the rule's entry.
fn formula_at(src: &SourceText, spec: &rulesim_schemas::RuleSpec, col0: usize) -> String {
    match spec.formula_offset {
        Some(off) => {
            let byte = spec
                .formula
                .char_indices()
                .nth(col0)
                .map_or(spec.formula.len(), |(b, _)| b);
            format!("{}:{}", src.name, src.line_col(off + byte))
        }
        None => src.locate(Some(&spec.span)),
    }
}

/// Character index of the first whole-word occurrence of `word` in `text`.
fn find_word(text: &str, word: &str) -> usize {
    let bytes = text.as_bytes();
    let is_word = |b: u8| b.is_ascii_alphanumeric() || b == b'_';
    let mut from = 0;
    while let Some(i) = text[from..].find(word).map(|i| i + from) {
        let before = i == 0 || !is_word(bytes[i - 1]);
        let j = i + word.len();
        let after = j >= bytes.len() || !is_word(bytes[j]);
        if before && after {
            return text[..i].chars().count();
        }
        from = i + 1;
    }
    0
}

/// A label parameter a rule set file sets that no label of the rules it applies to reads: a
/// leftover, or a parameter meant for another rule (`rulesim rules lint`'s `unused_parameter`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnusedParameter {
    /// The rule whose `labels` set it; `None` for the set's `[labels]` (then no rule reads it).
    pub rule: Option<String>,
    /// The parameter.
    pub name: String,
    /// Where it is set: `file:line:col`.
    pub at: String,
    /// The labels that read it.
    pub read_by: Vec<&'static str>,
}

impl RuleBook {
    /// The label parameters the file sets that no label of their rules reads, set-wide ones
    /// first, in file order.
    pub fn unused_parameters(&self) -> Vec<UnusedParameter> {
        let Ok(file) = RuleSetFile::parse(&self.source) else {
            return Vec::new(); // a book is only made from a file that parses
        };
        let read_by = |param: &str| -> Vec<&'static str> {
            crate::labels::LABELS
                .iter()
                .filter(|d| d.params.iter().any(|p| p.name == param))
                .map(|d| d.name)
                .collect()
        };
        let reads = |r: &BoundRule, param: &str| {
            r.atoms
                .iter()
                .any(|(l, _)| l.def().params.iter().any(|p| p.name == param))
        };
        let mut out = Vec::new();
        for (name, _, span) in file.labels.iter() {
            if !self.rules.iter().any(|r| reads(r, name)) {
                out.push(UnusedParameter {
                    rule: None,
                    name: name.to_string(),
                    at: self.source.locate(Some(&span)),
                    read_by: read_by(name),
                });
            }
        }
        for (spec, r) in file.rules.iter().zip(&self.rules) {
            for (name, _, span) in spec.labels.iter() {
                if !reads(r, name) {
                    out.push(UnusedParameter {
                        rule: Some(spec.name.clone()),
                        name: name.to_string(),
                        at: self.source.locate(Some(&span)),
                        read_by: read_by(name),
                    });
                }
            }
        }
        out
    }

    /// Parses, checks and compiles a rule set file.
    pub fn load(src: &SourceText) -> Result<RuleBook, RuleSetError> {
        let file = RuleSetFile::parse(src)?;
        Self::from_file(&file, src)
    }

    /// Compiles a parsed rule set file (`src` is its text, for positions).
    pub fn from_file(file: &RuleSetFile, src: &SourceText) -> Result<RuleBook, RuleSetError> {
        let options = CompileOptions::default();
        let set_params = LabelParams::default().overridden(src, &file.labels)?;
        let mut rules = Vec::with_capacity(file.rules.len());
        for spec in &file.rules {
            let rule_err = |col0: usize, message: String| RuleSetError::Rule {
                at: formula_at(src, spec, col0),
                rule: spec.name.clone(),
                message,
            };
            let formula = Formula::parse(&spec.formula).map_err(|e| {
                rule_err(
                    e.column.saturating_sub(1),
                    format!("expected {}, found {}", e.expected, e.found),
                )
            })?;
            for atom in formula.atoms() {
                let at = find_word(&spec.formula, &atom.name);
                let Some(label) = Label::from_name(&atom.name) else {
                    return Err(rule_err(
                        at,
                        format!(
                            "unknown label '{}'; known labels: {}",
                            atom.name,
                            Label::known_list()
                        ),
                    ));
                };
                match (label.per_agent(), atom.placeholder) {
                    (true, None) => {
                        return Err(rule_err(
                            at,
                            format!(
                                "label '{}' is about another agent: write {}#0 (or #1, ...)",
                                atom.name, atom.name
                            ),
                        ));
                    }
                    (false, Some(k)) => {
                        return Err(rule_err(
                            at,
                            format!(
                                "label '{}' is about the ego and takes no agent: write {} instead of {}#{k}",
                                atom.name, atom.name, atom.name
                            ),
                        ));
                    }
                    _ => {}
                }
            }
            let rule = Rule::new(&spec.name, formula, spec.weight, &options)
                .map_err(|e| rule_err(0, e.to_string()))?;
            let atoms = rule
                .atoms()
                .iter()
                .map(|a| {
                    let l = Label::from_name(&a.name).expect("checked above");
                    (l, a.placeholder)
                })
                .collect();
            rules.push(BoundRule {
                rule: Arc::new(rule),
                priority: spec.priority,
                params: set_params.overridden(src, &spec.labels)?,
                keep_exited: spec.keep_exited_agents,
                atoms,
            });
        }
        let mut book = RuleBook {
            name: file.name.clone(),
            source: src.clone(),
            rules,
            needs: LabelNeeds::default(),
        };
        book.needs = book.needs_of(0..book.rules.len());
        Ok(book)
    }

    /// Which expensive label quantities some of the rules (book indices) need: for a planner
    /// that monitors only some of them, whose label frames need not compute what the others
    /// read ([`RuleBook::needs`] is that of all).
    pub fn needs_of(&self, rules: impl IntoIterator<Item = usize>) -> LabelNeeds {
        let mut needs = LabelNeeds::default();
        for r in rules {
            let rule = &self.rules[r];
            for &(label, _) in &rule.atoms {
                needs.add(label, &rule.params);
            }
        }
        needs
    }

    /// The rule set's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The file it was loaded from (name and text, for recordings).
    pub fn source(&self) -> &SourceText {
        &self.source
    }

    /// The rules, in file order.
    pub fn rules(&self) -> &[BoundRule] {
        &self.rules
    }

    /// Which expensive label quantities the rules need.
    pub fn needs(&self) -> LabelNeeds {
        self.needs
    }

    /// Checks that the road provides every label the rules read (those whose definition
    /// requires a merge point, e.g. `merged`).
    pub fn check_road(&self, road: &Road) -> Result<(), RoadMismatch> {
        if road.merge_corridor().is_some() {
            return Ok(());
        }
        for r in &self.rules {
            if let Some((l, _)) = r.atoms.iter().find(|(l, _)| l.def().requires.merge_point) {
                return Err(RoadMismatch {
                    rule: r.name().to_string(),
                    label: l.name().to_string(),
                    map: road.name.clone(),
                });
            }
        }
        Ok(())
    }

    /// The letter of rule `r`'s instance for agent tuple `tuple` on a label frame (bit `i` =
    /// the rule's atom `i`). Agents not in the frame read as false; the rule book was checked
    /// against the road, so every label has a value. For many instances, [`RuleBook::letter_parts`]
    /// computes the same letters once per agent instead of once per instance.
    #[inline]
    pub fn letter(&self, r: usize, frame: &LabelFrame, tuple: &[u32]) -> u64 {
        let rule = &self.rules[r];
        let mut letter = 0u64;
        for (bit, &(label, ph)) in rule.atoms.iter().enumerate() {
            let on = match ph {
                None => frame.ego(label, &rule.params).unwrap_or(false),
                Some(k) => frame
                    .agent(AgentId(tuple[k as usize]))
                    .is_some_and(|a| a.get(label, &rule.params)),
            };
            letter |= u64::from(on) << bit;
        }
        letter
    }

    /// Rule `r`'s letters on a frame, split by placeholder: returns the ego part (the atoms
    /// without placeholder) and fills `parts` so that `parts[k * n + j]` holds the bits of the
    /// atoms with placeholder `#k` read for the frame's agent `j` (`n` = the frame's agent
    /// count). The letter of an instance is the OR of the ego part and, for every placeholder
    /// `k`, the part of the agent bound to it (nothing for an agent not in the frame), equal to
    /// [`RuleBook::letter`]; one pass over the agents serves every instance, so a two-placeholder
    /// rule with 380 instances costs 19 agent reads, not 380.
    pub fn letter_parts(&self, r: usize, frame: &LabelFrame, parts: &mut Vec<u64>) -> u64 {
        let rule = &self.rules[r];
        let agents = frame.agents();
        let n = agents.len();
        parts.clear();
        parts.resize(rule.rule.placeholders() as usize * n, 0);
        let mut ego = 0u64;
        for (bit, &(label, ph)) in rule.atoms.iter().enumerate() {
            match ph {
                None => ego |= u64::from(frame.ego(label, &rule.params).unwrap_or(false)) << bit,
                Some(k) => {
                    let row = &mut parts[k as usize * n..(k as usize + 1) * n];
                    for (p, a) in row.iter_mut().zip(agents) {
                        *p |= u64::from(a.get(label, &rule.params)) << bit;
                    }
                }
            }
        }
        ego
    }
}

/// Violations of one rule over an episode.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RuleTally {
    /// Number of violations (final transits included).
    pub count: u32,
    /// Tick of the first violation.
    pub first_tick: Option<u64>,
}

/// The LTL evaluators of one episode: one per rule, over all its instances.
#[derive(Debug, Clone)]
pub struct LtlEvaluators {
    book: Arc<RuleBook>,
    instances: Vec<RuleInstances>,
    frame: LabelFrame,
    others: Vec<u32>,
    parts: Vec<u64>,
    tallies: Vec<RuleTally>,
    events: Vec<ViolationEvent>,
    finished: bool,
}

impl LtlEvaluators {
    /// Fresh evaluators for a rule book.
    pub fn new(book: Arc<RuleBook>) -> Self {
        let instances = book
            .rules
            .iter()
            .map(|r| RuleInstances::new(r.rule.clone()))
            .collect();
        let tallies = vec![RuleTally::default(); book.rules.len()];
        Self {
            book,
            instances,
            frame: LabelFrame::new(),
            others: Vec::new(),
            parts: Vec::new(),
            tallies,
            events: Vec::new(),
            finished: false,
        }
    }

    /// The rule book.
    pub fn book(&self) -> &Arc<RuleBook> {
        &self.book
    }

    /// Reads the labels of the world's current state (the initial state at tick 0 included):
    /// syncs the instances with the current other agents, then steps every instance. Returns
    /// how many violations this state added.
    pub fn step(&mut self, w: &crate::World) -> usize {
        self.frame.compute(w, self.book.needs);
        let before = self.events.len();
        let tick = w.tick();
        for (r, inst) in self.instances.iter_mut().enumerate() {
            self.book.rules[r].agents_of(&self.frame, &mut self.others);
            inst.sync_agents(&self.others);
            let ego = self.book.letter_parts(r, &self.frame, &mut self.parts);
            let (parts, agents) = (&self.parts, self.frame.agents());
            let n = agents.len();
            let penalty = inst.step_with(|tuple| {
                let mut letter = ego;
                for (k, id) in tuple.iter().enumerate() {
                    if let Ok(j) = agents.binary_search_by_key(id, |a| a.id.get()) {
                        letter |= parts[k * n + j];
                    }
                }
                letter
            });
            if penalty != 0.0 {
                for i in inst.instances() {
                    if i.last_penalty() != 0.0 {
                        self.events.push(ViolationEvent {
                            rule: self.book.rules[r].name().to_string(),
                            tick,
                            agents: i.tuple().to_vec(),
                            at_end: false,
                        });
                        let t = &mut self.tallies[r];
                        t.count += 1;
                        t.first_tick.get_or_insert(tick);
                    }
                }
            }
        }
        self.events.len() - before
    }

    /// The final transit of every remaining instance at the end of the episode (`tick`: the
    /// last tick). Only the first call counts.
    pub fn finish(&mut self, tick: u64) -> usize {
        if self.finished {
            return 0;
        }
        self.finished = true;
        let before = self.events.len();
        for (r, inst) in self.instances.iter().enumerate() {
            let m = inst.rule().monitor();
            for i in inst.instances() {
                if m.final_transit(&i.state()) != 0.0 {
                    self.events.push(ViolationEvent {
                        rule: self.book.rules[r].name().to_string(),
                        tick,
                        agents: i.tuple().to_vec(),
                        at_end: true,
                    });
                    let t = &mut self.tallies[r];
                    t.count += 1;
                    t.first_tick.get_or_insert(tick);
                }
            }
        }
        self.events.len() - before
    }

    /// Per rule (file order): the tally so far.
    pub fn tallies(&self) -> &[RuleTally] {
        &self.tallies
    }

    /// Per rule (file order): its name and tally.
    pub fn named_tallies(&self) -> impl Iterator<Item = (&str, &RuleTally)> {
        self.book
            .rules
            .iter()
            .map(BoundRule::name)
            .zip(&self.tallies)
    }

    /// Every violation so far, in order.
    pub fn events(&self) -> &[ViolationEvent] {
        &self.events
    }

    /// The instances of rule `r` (for tests and tools).
    pub fn instances(&self, r: usize) -> &RuleInstances {
        &self.instances[r]
    }

    /// The labels of the last state read.
    pub fn frame(&self) -> &LabelFrame {
        &self.frame
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn src(t: &str) -> SourceText {
        SourceText::new("r.toml", t)
    }

    fn set(rules: &str) -> String {
        format!("format = \"rulesim-rules\"\nversion = 1\nname = \"t\"\n{rules}")
    }

    #[test]
    fn unknown_label_lists_known_ones_with_position() {
        let t = set("[[rules]]\nname = \"a\"\nformula = \"G (sd_front & tailgate)\"\n");
        let e = RuleBook::load(&src(&t)).unwrap_err().to_string();
        assert!(
            e.starts_with(
                "r.toml:6:26: rule 'a': unknown label 'tailgate'; known labels: in_direct_front#k"
            ),
            "{e}"
        );
    }

    #[test]
    fn parameters_no_label_of_their_rules_reads_are_found() {
        let t = format!(
            "{}[labels]\nnear_distance_m = 5.0\nsd_reaction_time_s = 1.5\n\
             [[rules]]\nname = \"sd\"\nformula = \"G sd_front\"\n\
             labels = {{ lane_end_distance_m = 40.0, sd_decel_ego = -6.0 }}\n",
            set("")
        );
        let u = RuleBook::load(&src(&t)).unwrap().unused_parameters();
        let got: Vec<(Option<&str>, &str, &str)> = u
            .iter()
            .map(|u| (u.rule.as_deref(), u.name.as_str(), u.at.as_str()))
            .collect();
        assert_eq!(
            got,
            vec![
                (None, "near_distance_m", "r.toml:5:19"),
                (Some("sd"), "lane_end_distance_m", "r.toml:10:34"),
            ]
        );
        assert_eq!(u[0].read_by, vec!["near"]);
        // the bundled merge rules set only what their labels read
        let merge = SourceText::new(
            "merge.toml",
            include_str!("../../../scenarios/rules/merge.toml"),
        );
        assert_eq!(RuleBook::load(&merge).unwrap().unused_parameters(), vec![]);
    }

    #[test]
    fn bad_formula_names_rule_and_column() {
        let t = set("[[rules]]\nname = \"zip\"\nformula = \"G (sd_front &)\"\n");
        let e = RuleBook::load(&src(&t)).unwrap_err().to_string();
        assert!(e.starts_with("r.toml:6:25: rule 'zip': expected"), "{e}");
    }

    #[test]
    fn placeholder_misuse_is_explained() {
        let t = set("[[rules]]\nname = \"a\"\nformula = \"G !near\"\n");
        let e = RuleBook::load(&src(&t)).unwrap_err().to_string();
        assert!(e.contains("write near#0"), "{e}");
        let t = set("[[rules]]\nname = \"a\"\nformula = \"G !collide#1\"\n");
        let e = RuleBook::load(&src(&t)).unwrap_err().to_string();
        assert!(e.contains("takes no agent"), "{e}");
    }

    #[test]
    fn needs_follow_the_labels_used() {
        let t = set("[[rules]]\nname = \"a\"\nformula = \"G !near#0\"\n");
        let b = RuleBook::load(&src(&t)).unwrap();
        assert!(b.needs().distance && !b.needs().collide);
        let t = set("[[rules]]\nname = \"a\"\nformula = \"G !collide\"\n");
        let b = RuleBook::load(&src(&t)).unwrap();
        assert!(!b.needs().distance && b.needs().collide);
        // a subset needs only what its rules read; the largest `near` threshold among them
        let t = set("[[rules]]\nname = \"a\"\nformula = \"G !collide\"\n\
             [[rules]]\nname = \"b\"\nformula = \"G !near#0\"\nlabels = { near_distance_m = 4.0 }\n\
             [[rules]]\nname = \"c\"\nformula = \"G !near#0\"\nlabels = { near_distance_m = 9.0 }\n");
        let b = RuleBook::load(&src(&t)).unwrap();
        let all = b.needs();
        assert!(all.distance && all.collide && all.near_limit == 9.0);
        let some = b.needs_of([1]);
        assert!(some.distance && !some.collide && some.near_limit == 4.0);
        let none = b.needs_of([]);
        assert!(!none.distance && !none.collide && none.near_limit.is_infinite());
    }

    /// Parameter overrides are checked against the label table, at the value's position.
    #[test]
    fn parameter_overrides_are_checked_with_positions() {
        let t = set(
            "[labels]\nsd_reaction_time_s = -1.0\n[[rules]]\nname = \"a\"\nformula = \"G sd_front\"\n",
        );
        let e = RuleBook::load(&src(&t)).unwrap_err().to_string();
        assert_eq!(
            e,
            "r.toml:5:22: sd_reaction_time_s must be a finite number of seconds >= 0, found -1"
        );
        let t =
            set("[[rules]]\nname = \"a\"\nformula = \"G sd_front\"\nlabels = { near_m = 4.0 }\n");
        let e = RuleBook::load(&src(&t)).unwrap_err().to_string();
        assert!(
            e.starts_with(
                "r.toml:7:21: unknown label parameter 'near_m'; known parameters: near_distance_m, "
            ),
            "{e}"
        );
        // the set's value, then the rule's
        let t = set(
            "[labels]\nsd_decel_ego = -5.0\n[[rules]]\nname = \"a\"\nformula = \"G sd_front\"\n\
             [[rules]]\nname = \"b\"\nformula = \"G sd_rear\"\nlabels = { sd_decel_ego = -6.0 }\n",
        );
        let b = RuleBook::load(&src(&t)).unwrap();
        assert_eq!(b.rules()[0].params.get("sd_decel_ego"), Some(-5.0));
        assert_eq!(b.rules()[1].params.of(Label::SdRear)[1], -6.0);
        assert_eq!(b.rules()[1].params.of(Label::SdFront)[1], -6.0);
        assert!(b.needs().follower && !b.needs_of([0]).follower);
    }

    #[test]
    fn find_word_matches_whole_words() {
        assert_eq!(find_word("merged_ego & merged#0", "merged"), 13);
        assert_eq!(find_word("a & b", "c"), 0);
    }
}
