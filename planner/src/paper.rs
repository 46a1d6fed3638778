//! The paper's parameters in one place. The defaults of the planner
//! ([`PlannerSettings`](crate::PlannerSettings)), the pick preparation
//! ([`PickSettings`](crate::scene::PickSettings)), the baselines' collision settings, the
//! benchmark and the CLI's perception all read them from [`PAPER`], so an ablation changes one
//! number, and a default cannot drift between the planner and what judges it.

/// The parameters of *BOMP: Bin-Optimized Motion Planning* (§IV–V) that several parts share.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperParameters {
    /// Segments of the trajectory, H (§IV-C).
    pub horizon: usize,
    /// Inflation of the robot's and box's shapes in collision checks, m (§IV-D: 1 cm).
    pub inflation: f64,
    /// Penetration of the inflated shapes still accepted, m (the 1 cm tolerance).
    pub acceptance_tolerance: f64,
    /// Collision samples per segment inside the SQP.
    pub samples_per_segment: usize,
    /// Weight of the ℓ1 collision penalty, μ.
    pub collision_weight: f64,
    /// Initial trust region on positions, rad.
    pub trust_box: f64,
    /// Rows × columns of the height map (§IV-A: 30 × 40 over the bin).
    pub grid: (usize, usize),
    /// The four box sizes of the experiments (4×4×2, 6×4×3, 7×5×2, 9×6×3 in), m.
    pub box_sizes: [[f64; 3]; 4],
    /// How much closer than at the start a start contact may come, m.
    pub separation_tolerance: f64,
    /// A grasped box deeper than this in the model at the start is a start in collision, m.
    pub max_start_penetration: f64,
}

/// The values used throughout bomp.
pub const PAPER: PaperParameters = PaperParameters {
    horizon: 16,
    inflation: 0.01,
    acceptance_tolerance: 0.01,
    samples_per_segment: 50,
    collision_weight: 1e4,
    trust_box: 0.1,
    grid: (30, 40),
    box_sizes: bomp_environments::PAPER_BOX_SIZES,
    separation_tolerance: 0.001,
    max_start_penetration: 0.05,
};
