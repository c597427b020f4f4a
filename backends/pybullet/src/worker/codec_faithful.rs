//! The worker protocol's encoding of the faithful twin's parts ([`FaithfulParts`]) of a compiled
//! model: a presence byte, then the passive joints, the tendons and the mapped contact softness.

use super::codec::{Decode, In, Out};
use crate::backend::ContactCompliance;
use crate::faithful::{FaithfulParts, MAX_PASSIVE, PassiveJoint, Tendon};
use rat_core::leg::NUM_JOINTS;
use rat_core::nalgebra::Vector2;
use rat_core::tendon::{LimitPenalty, TendonClosedForm};

impl Out {
    pub(crate) fn faithful(&mut self, f: Option<&FaithfulParts>) {
        let Some(f) = f else {
            self.u8(0);
            return;
        };
        self.u8(1);
        self.u32(f.passive.len() as u32);
        for p in &f.passive {
            self.str(&p.name);
            self.f64s(&[
                p.stiffness,
                p.rest_rad,
                p.damping,
                p.armature,
                p.link_inertia,
                p.start_rad,
                p.range_rad.0,
                p.range_rad.1,
            ]);
            self.u32(p.parent_servo.map_or(u32::MAX, |j| j as u32));
        }
        self.u32(f.tendons.len() as u32);
        for t in &f.tendons {
            self.u32(t.reel_joint as u32);
            self.u32(t.knee as u32);
            let c = &t.closed_form;
            self.f64s(&[
                c.reel_length_at_zero_m,
                c.reel_moment_arm_m,
                c.knee.x,
                c.knee.y,
                c.pickup_from_knee.x,
                c.pickup_from_knee.y,
                c.wrapped_m2_rad.0,
                c.wrapped_m2_rad.1,
                t.length_max_m,
                t.penalty.k_per_s2,
                t.penalty.gain,
                t.penalty.saturation_m,
                t.reel_inertia,
                t.knee_inertia,
            ]);
        }
        match f.contact {
            None => self.u8(0),
            Some(c) => {
                self.u8(1);
                self.f64s(&[c.stiffness_n_per_m, c.damping_ns_per_m, c.restitution]);
            }
        }
    }
}

impl In<'_> {
    pub(crate) fn faithful(&mut self) -> Decode<Option<FaithfulParts>> {
        if self.u8()? == 0 {
            return Ok(None);
        }
        let n = self.u32()? as usize;
        if n > MAX_PASSIVE {
            return Err(format!("{n} passive joints (at most {MAX_PASSIVE})"));
        }
        let mut passive = Vec::with_capacity(n);
        for _ in 0..n {
            let name = self.str()?;
            let [
                stiffness,
                rest_rad,
                damping,
                armature,
                link_inertia,
                start_rad,
                lo,
                hi,
            ] = self.f64s::<8>()?;
            let parent_servo = match self.u32()? {
                u32::MAX => None,
                j if (j as usize) < NUM_JOINTS => Some(j as usize),
                j => return Err(format!("passive joint {name}: parent servo {j}")),
            };
            passive.push(PassiveJoint {
                parent_servo,
                name,
                stiffness,
                rest_rad,
                damping,
                armature,
                link_inertia,
                start_rad,
                range_rad: (lo, hi),
            });
        }
        let n = self.u32()? as usize;
        if n > 4 {
            return Err(format!("{n} tendons (at most one per leg)"));
        }
        let mut tendons = Vec::with_capacity(n);
        for _ in 0..n {
            let reel_joint = self.u32()? as usize;
            let knee = self.u32()? as usize;
            if reel_joint >= NUM_JOINTS || knee >= passive.len() {
                return Err(format!("tendon on joint {reel_joint} and knee {knee}"));
            }
            let v = self.f64s::<14>()?;
            tendons.push(Tendon {
                reel_joint,
                knee,
                closed_form: TendonClosedForm {
                    reel_length_at_zero_m: v[0],
                    reel_moment_arm_m: v[1],
                    knee: Vector2::new(v[2], v[3]),
                    pickup_from_knee: Vector2::new(v[4], v[5]),
                    wrapped_m2_rad: (v[6], v[7]),
                },
                length_max_m: v[8],
                penalty: LimitPenalty {
                    k_per_s2: v[9],
                    gain: v[10],
                    saturation_m: v[11],
                },
                reel_inertia: v[12],
                knee_inertia: v[13],
            });
        }
        let contact = match self.u8()? {
            0 => None,
            _ => {
                let [stiffness_n_per_m, damping_ns_per_m, restitution] = self.f64s::<3>()?;
                Some(ContactCompliance {
                    stiffness_n_per_m,
                    damping_ns_per_m,
                    restitution,
                })
            }
        };
        Ok(Some(FaithfulParts {
            passive,
            tendons,
            contact,
        }))
    }
}
