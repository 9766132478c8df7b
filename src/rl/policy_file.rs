//! The policy file of a learner (`policies/robot_<i>.bin`): its networks,
//! online and target, tagged by algorithm, so a file is only ever loaded by
//! the algorithm that wrote it.
//!
//! Format (all little-endian): an 8-byte magic naming the algorithm and
//! the format version ([`DDPG`], [`TD3`]), `u32` network count, then per
//! network: `u32` number of layer sizes, each size as `u32`, `u32` output
//! activation (0 Identity, 1 Relu, 2 Tanh), `u64` parameter count, the
//! parameters as `f32` in [`Mlp`] layout.

use crate::nn::{Activation, Mlp};
use crate::rl::learner::LearnerError;

/// DDPG: actor, critic, target actor, target critic.
pub const DDPG: &[u8; 8] = b"ENCDDPG1";
/// TD3: actor, critic 1, critic 2, target actor, target critic 1, target
/// critic 2.
pub const TD3: &[u8; 8] = b"ENCTD3_1";

/// Every magic this build writes, with the algorithm's name for errors
/// and its `learner.algorithm` value.
const KNOWN: [(&[u8; 8], &str, &str); 2] = [(DDPG, "DDPG", "Ddpg"), (TD3, "TD3", "Td3(...)")];

/// The bytes of a policy file with `magic` holding `nets` in order.
pub fn encode(magic: &[u8; 8], nets: &[&Mlp]) -> Vec<u8> {
    let mut v = magic.to_vec();
    v.extend_from_slice(&(nets.len() as u32).to_le_bytes());
    for n in nets {
        v.extend_from_slice(&(n.sizes().len() as u32).to_le_bytes());
        for &sz in n.sizes() {
            v.extend_from_slice(&(sz as u32).to_le_bytes());
        }
        let act = match n.out_act() {
            Activation::Identity => 0u32,
            Activation::Relu => 1,
            Activation::Tanh => 2,
        };
        v.extend_from_slice(&act.to_le_bytes());
        v.extend_from_slice(&(n.n_params() as u64).to_le_bytes());
        for &p in n.params() {
            v.extend_from_slice(&p.to_le_bytes());
        }
    }
    v
}

/// The parameters of every network of a policy file (`path` in errors),
/// which must carry `magic` and networks shaped as `nets`. A file of
/// another algorithm is named as such.
pub fn decode(bytes: &[u8], magic: &[u8; 8], nets: &[&Mlp], learner: u32, path: &str) -> Result<Vec<Vec<f32>>, LearnerError> {
    let err = |reason: &str| LearnerError::Format { learner, path: path.to_string(), reason: reason.to_string() };
    let mut pos = 0usize;
    let mut take = |n: usize| -> Result<&[u8], LearnerError> {
        let s = bytes.get(pos..pos + n).ok_or_else(|| err("truncated"))?;
        pos += n;
        Ok(s)
    };
    let found = take(8)?;
    if found != magic {
        let name = |m: &[u8]| KNOWN.iter().find(|k| k.0 == m).map(|k| (k.1, k.2));
        return Err(match (name(found), name(magic)) {
            (Some((theirs, _)), Some((ours, setting))) => err(&format!(
                "a {theirs} policy file, but this learner is {ours} (learner.algorithm: {setting}); load it into a run whose spec trains {theirs}"
            )),
            _ => err("bad magic"),
        });
    }
    let u32_of = |s: &[u8]| u32::from_le_bytes(s.try_into().unwrap());
    if u32_of(take(4)?) as usize != nets.len() {
        return Err(err(&format!("expected {} networks", nets.len())));
    }
    let mut loaded: Vec<Vec<f32>> = Vec::with_capacity(nets.len());
    for n in nets {
        let ns = u32_of(take(4)?) as usize;
        if ns != n.sizes().len() {
            return Err(err("layer count mismatch"));
        }
        for &sz in n.sizes() {
            if u32_of(take(4)?) as usize != sz {
                return Err(err("layer size mismatch"));
            }
        }
        let _act = u32_of(take(4)?);
        let np = u64::from_le_bytes(take(8)?.try_into().unwrap()) as usize;
        if np != n.n_params() {
            return Err(err("parameter count mismatch"));
        }
        let raw = take(4 * np)?;
        loaded.push(raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect());
    }
    if pos != bytes.len() {
        return Err(err("trailing bytes"));
    }
    Ok(loaded)
}
