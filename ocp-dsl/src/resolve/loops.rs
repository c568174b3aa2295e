//! `for` iterators, sums and the instantiation of definitions.

use super::*;

impl<'a> Resolver<'a> {
    pub(super) fn expand_iters(
        &mut self,
        iters: &[ast::Iter],
        sc: &Scope,
    ) -> Option<Vec<Vec<(String, i64)>>> {
        let mut combos: Vec<Vec<(String, i64)>> = vec![vec![]];
        for it in iters {
            if self.globals.contains_key(&it.var.name) || builtins::lookup(&it.var.name).is_some() {
                self.err(
                    "E004",
                    it.var.span,
                    format!(
                        "the loop index '{}' shadows a declared name; choose another",
                        it.var.name
                    ),
                );
                return None;
            }
            let mut next = Vec::new();
            for combo in &combos {
                let mut s = sc.clone();
                for (n, v) in combo {
                    s.vars.push((n.clone(), Bind::Int(*v)));
                }
                let values: Vec<i64> = match &it.domain {
                    IterDomain::Range(a, b) => {
                        let lo = self.const_int(a, "a range end", &s)?;
                        let hi = self.const_int(b, "a range end", &s)?;
                        if hi - lo > 100_000 {
                            self.err(
                                "E022",
                                it.span,
                                "a for range may have at most 100000 values",
                            );
                            return None;
                        }
                        (lo..=hi).collect()
                    }
                    IterDomain::Table(t) => {
                        match self.globals.get(&t.name).copied() {
                            Some(Decl {
                                kind: DeclKind::Table,
                                index,
                                ..
                            }) => (1..=self.tables[index].cells.len() as i64).collect(),
                            Some(d) => {
                                self.err(
                                "E022",
                                t.span,
                                format!("a for loop runs over a table or a range a..b; '{}' is {} {}", t.name, d.kind.article(), d.kind.noun()),
                            );
                                return None;
                            }
                            None => {
                                self.unknown_name(t, &s);
                                return None;
                            }
                        }
                    }
                };
                if next.len() + values.len() > MAX_FOR_ITEMS {
                    self.err(
                        "E022",
                        it.span,
                        format!("a for loop may expand to at most {MAX_FOR_ITEMS} items"),
                    );
                    return None;
                }
                for v in values {
                    let mut c = combo.clone();
                    c.push((it.var.name.clone(), v));
                    next.push(c);
                }
            }
            combos = next;
        }
        Some(combos)
    }

    /// `sum(k in set, e)`: the terms lowered one binding at a time; an empty
    /// set sums to 0. Every term must have one unit. The terms are added
    /// pairwise, so a long sum stays a shallow tree.
    pub(super) fn lower_sum(
        &mut self,
        iters: &[ast::Iter],
        body: &Expr,
        ctx: Ctx,
        sc: &Scope,
    ) -> Option<L> {
        let combos = self.expand_iters(iters, sc)?;
        let mut terms: Vec<L> = Vec::with_capacity(combos.len());
        for combo in combos {
            let mut s = sc.clone();
            for (n, v) in combo {
                s.vars.push((n, Bind::Int(v)));
            }
            let term = self.lower(body, ctx, &s)?;
            if let Some(first) = terms.first() {
                let first = first.clone();
                if !self.same_unit(
                    "E070",
                    &first,
                    &term,
                    body.span,
                    body.span,
                    "the terms of a sum",
                ) {
                    return None;
                }
            }
            terms.push(term);
        }
        let unit = terms.iter().fold(U::Literal, |u, t| join_units(u, t.unit));
        let mut exs: Vec<Ex> = terms.into_iter().map(|t| t.ex).collect();
        if exs.is_empty() {
            return Some(L::lit(0.0));
        }
        while exs.len() > 1 {
            let mut next = Vec::with_capacity(exs.len().div_ceil(2));
            let mut it = exs.into_iter();
            while let Some(a) = it.next() {
                next.push(match it.next() {
                    Some(b) => Ex::add(a, b),
                    None => a,
                });
            }
            exs = next;
        }
        Some(L {
            ex: exs.pop().unwrap(),
            unit,
        })
    }

    pub(super) fn instantiate_defs(&mut self, items: &'a [DefItem], env: &[(String, i64)]) {
        for it in items {
            match it {
                DefItem::For(iters, inner, _) => {
                    let mut sc = Scope::default();
                    for (n, v) in env {
                        sc.vars.push((n.clone(), Bind::Int(*v)));
                    }
                    let Some(combos) = self.expand_iters(iters, &sc) else {
                        continue;
                    };
                    for c in combos {
                        let mut e = env.to_vec();
                        e.extend(c);
                        self.instantiate_defs(inner, &e);
                    }
                }
                DefItem::Entry(entry) => {
                    let Some(Decl {
                        kind: DeclKind::Definition,
                        index,
                        ..
                    }) = self.globals.get(&entry.name.name).copied()
                    else {
                        continue;
                    };
                    let mut key = Vec::new();
                    let mut ok = true;
                    for ix in &entry.indices {
                        match env.iter().rev().find(|(n, _)| *n == ix.name) {
                            Some((_, v)) => key.push(*v),
                            None => {
                                self.err(
                                    "E004",
                                    ix.span,
                                    format!(
                                        "the index '{}' of '{}' is not a for index around it",
                                        ix.name, entry.name.name
                                    ),
                                );
                                ok = false;
                            }
                        }
                    }
                    if !ok {
                        continue;
                    }
                    if self.defs[index].instances.contains_key(&key) {
                        let line = self.line(self.defs[index].span);
                        self.err(
                            "E002",
                            entry.name.span,
                            format!(
                                "'{}' is defined twice for the same index (first at line {line})",
                                entry.name.name
                            ),
                        );
                        continue;
                    }
                    self.defs[index].instances.insert(
                        key,
                        DefInstance {
                            entry,
                            env: env.to_vec(),
                        },
                    );
                }
            }
        }
    }

    // ------------------------------------------------------------ driver
}

#[cfg(test)]
mod tests {
    use super::codes_of;

    #[test]
    fn loops_sum_and_define_by_index() {
        assert!(codes_of("sum(k in 1..3, u) / 3", "").is_empty());
        assert!(codes_of("a[2] / 2", "for k in 1..2 { a[k] = k * u; }").is_empty());
        assert_eq!(codes_of("sum(x in 1..3, u) / 3", ""), vec!["E004"]);
        let twice = "for k in 1..2 { a[k] = k * u; } for k in 1..1 { a[k] = u; }";
        assert!(codes_of("a[1]", twice).contains(&"E002"));
    }
}
