//! A block's state as little-endian bytes, for checkpoints that restore every bit.

use crate::storage::Storage;

/// A block's complete state as little-endian bytes: `tag`, the storage's name, the step
/// count, the populations, the force field (its length, 0 for none, then its values)
/// and the velocity field.
pub(crate) fn write_state<S: Storage>(
    out: &mut dyn std::io::Write,
    tag: &[u8; 4],
    steps: u64,
    pops: &[S],
    force: Option<&[[f64; 3]]>,
    velocity: &[[f64; 3]],
) -> std::io::Result<()> {
    out.write_all(tag)?;
    out.write_all(S::NAME.as_bytes())?;
    out.write_all(&steps.to_le_bytes())?;
    out.write_all(&(pops.len() as u64).to_le_bytes())?;
    for v in pops {
        out.write_all(&v.bits().to_le_bytes())?;
    }
    let force = force.unwrap_or(&[]);
    out.write_all(&(force.len() as u64).to_le_bytes())?;
    for f in force.iter().chain(velocity) {
        for c in f {
            out.write_all(&c.to_bits().to_le_bytes())?;
        }
    }
    Ok(())
}

/// The state [`write_state`] wrote: (steps, populations, force, velocity).
pub(crate) type State<S> = (u64, Vec<S>, Option<Vec<[f64; 3]>>, Vec<[f64; 3]>);

/// Read a state written by [`write_state`] with one of `tags` for `pops` populations
/// and `sites` sites, everything before returning (so that a failed read changes
/// nothing); `what` is the error for another tag or storage. Returns the index of the
/// tag found with the state.
pub(crate) fn read_state<S: Storage>(
    input: &mut dyn std::io::Read,
    tags: &[&[u8; 4]],
    what: &str,
    pops: usize,
    sites: usize,
) -> std::io::Result<(usize, State<S>)> {
    let bad = |m: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, m.to_string());
    let mut head = [0u8; 7];
    input.read_exact(&mut head)?;
    let found = tags.iter().position(|t| &head[..4] == *t);
    let Some(found) = found.filter(|_| &head[4..] == S::NAME.as_bytes()) else {
        return Err(bad(what));
    };
    let mut b8 = [0u8; 8];
    let mut u64_ = |r: &mut dyn std::io::Read| -> std::io::Result<u64> {
        r.read_exact(&mut b8)?;
        Ok(u64::from_le_bytes(b8))
    };
    let steps = u64_(input)?;
    if u64_(input)? as usize != pops {
        return Err(bad("the checkpoint is of a block of another size"));
    }
    let mut f = Vec::with_capacity(pops);
    for _ in 0..pops {
        f.push(S::from_bits(u64_(input)?));
    }
    let nf = u64_(input)? as usize;
    if nf != 0 && nf != sites {
        return Err(bad("the checkpoint's force field has the wrong size"));
    }
    let mut read3 = |k: usize| -> std::io::Result<Vec<[f64; 3]>> {
        let mut v = vec![[0.0; 3]; k];
        for e in &mut v {
            for c in e.iter_mut() {
                *c = f64::from_bits(u64_(input)?);
            }
        }
        Ok(v)
    };
    let force = if nf == 0 { None } else { Some(read3(nf)?) };
    let velocity = read3(sites)?;
    Ok((found, (steps, f, force, velocity)))
}
