use anyhow::{bail, Context, Result};

/// A small argument reader: positionals, `--flag`, `--key value` and `--key=value`.
pub struct Args {
    items: Vec<String>,
}

impl Args {
    pub fn new(mut argv: Vec<String>) -> Args {
        if !argv.is_empty() {
            argv.remove(0);
        }
        Args { items: argv }
    }
    pub fn next_positional(&mut self) -> Option<String> {
        let i = self
            .items
            .iter()
            .position(|a| !a.starts_with("--") || a == "--")?;
        Some(self.items.remove(i))
    }
    pub fn flag(&mut self, name: &str) -> bool {
        let before = self.items.len();
        self.items.retain(|a| a != name);
        self.items.len() != before
    }
    /// Every value of a repeatable option.
    pub fn values(&mut self, name: &str) -> Result<Vec<String>> {
        let mut out = Vec::new();
        let prefix = format!("{name}=");
        let mut i = 0;
        while i < self.items.len() {
            if self.items[i] == name {
                if i + 1 >= self.items.len() {
                    bail!("{name} needs a value");
                }
                out.push(self.items.remove(i + 1));
                self.items.remove(i);
            } else if let Some(v) = self.items[i].strip_prefix(&prefix) {
                out.push(v.to_string());
                self.items.remove(i);
            } else {
                i += 1;
            }
        }
        Ok(out)
    }
    pub fn value(&mut self, name: &str) -> Result<Option<String>> {
        let mut v = self.values(name)?;
        if v.len() > 1 {
            bail!("{name} given more than once");
        }
        Ok(v.pop())
    }
    /// Fails on anything left over.
    pub fn finish(self) -> Result<()> {
        if let Some(a) = self.items.first() {
            bail!("unexpected argument '{a}'");
        }
        Ok(())
    }
}

/// Parses `name=value` pairs with numeric values (for `--set`).
pub fn parse_sets(items: &[String]) -> Result<Vec<(String, f64)>> {
    items
        .iter()
        .map(|s| {
            let (k, v) = s
                .split_once('=')
                .with_context(|| format!("--set takes name=value, found '{s}'"))?;
            let v: f64 = v
                .trim()
                .parse()
                .with_context(|| format!("--set {k}: '{v}' is not a number"))?;
            if !v.is_finite() {
                bail!("--set {k}: the value must be finite");
            }
            Ok((k.trim().to_string(), v))
        })
        .collect()
}
