// The node loop of ffplanner's transcription in compiled code: Pinocchio's analytic RNEA
// derivatives at every node of a grid with the outputs and their Jacobians
// (ffplanner/model/system.py, System.evaluate_nodes), the forward dynamics of the
// accuracy estimate's RK4 stages (ffplanner/analysis/defects.py) and their derivatives
// (its linearization, ffplanner/analysis/linearization.py), and the band LU of the
// QPs' narrow bands (ffplanner/solvers/band_lu.py). Called with Pinocchio's own Model and Data objects: the module
// links the libboost_python and libeigenpy that pinocchio's bindings registered them in.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/spatial.hpp>

#include "kernels.hpp"

#include <eigenpy/eigenpy.hpp>
#include <boost/python.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#define FFP_STR2(x) #x
#define FFP_STR(x) FFP_STR2(x)

namespace bp = boost::python;
using ffp::IdxVec;
using ffp::RowMat;

namespace {

void check_rows(const char *name, Eigen::Index rows, Eigen::Index want, Eigen::Index cols,
                Eigen::Index want_cols) {
  if (rows != want || cols != want_cols) {
    throw std::invalid_argument(std::string(name) + ": expected shape (" + std::to_string(want) +
                                ", " + std::to_string(want_cols) + "), got (" +
                                std::to_string(rows) + ", " + std::to_string(cols) + ")");
  }
}

// Q (N, nq), V and A (N, nv): Pinocchio's RNEA derivatives at every node into DQ, DV, M
// (N nv, nv; M symmetric, Pinocchio fills its upper triangle) and TAU (N, nv), and the
// outputs into Y (N, ny) and JY (N ny, nv). Output o is (frame, kind, relative frame) =
// outputs[3 o : 3 o + 3], the relative frame -1 for the world: a position (kind 0: the
// translation, LOCAL_WORLD_ALIGNED Jacobian; relative: R_r^T (p_f - p_r)) or an
// orientation (kind 1: log3(R_ref^T R) with R_ref = refs[3 o : 3 o + 3] and R = R_f or
// R_r^T R_f, Jacobian Jlog3 times the LOCAL angular velocity of f, relative to r's); row r
// of y is component rows[2 r + 1] of output rows[2 r]. The formulas of
// ffplanner/model/output_kinematics.py (OutputKinematics.value and .jacobian).
void evaluate_nodes(const pinocchio::Model &model, pinocchio::Data &data,
                    const Eigen::Ref<const RowMat> &Q, const Eigen::Ref<const RowMat> &V,
                    const Eigen::Ref<const RowMat> &A, Eigen::Ref<RowMat> DQ,
                    Eigen::Ref<RowMat> DV, Eigen::Ref<RowMat> M, Eigen::Ref<RowMat> TAU,
                    Eigen::Ref<RowMat> Y, Eigen::Ref<RowMat> JY,
                    const Eigen::Ref<const IdxVec> &outputs, const Eigen::Ref<const RowMat> &refs,
                    const Eigen::Ref<const IdxVec> &rows) {
  const Eigen::Index nv = model.nv, nq = model.nq, N = Q.rows(), no = outputs.size() / 3;
  const Eigen::Index ny = rows.size() / 2;
  auto frames = [&](Eigen::Index o) { return outputs[3 * o]; };
  auto kinds = [&](Eigen::Index o) { return outputs[3 * o + 1]; };
  auto relative = [&](Eigen::Index o) { return outputs[3 * o + 2]; };
  auto outs = [&](Eigen::Index r) { return rows[2 * r]; };
  auto comps = [&](Eigen::Index r) { return rows[2 * r + 1]; };
  check_rows("Q", Q.rows(), N, Q.cols(), nq);
  check_rows("V", V.rows(), N, V.cols(), nv);
  check_rows("A", A.rows(), N, A.cols(), nv);
  check_rows("DQ", DQ.rows(), N * nv, DQ.cols(), nv);
  check_rows("DV", DV.rows(), N * nv, DV.cols(), nv);
  check_rows("M", M.rows(), N * nv, M.cols(), nv);
  check_rows("TAU", TAU.rows(), N, TAU.cols(), nv);
  check_rows("Y", Y.rows(), N, Y.cols(), ny);
  check_rows("JY", JY.rows(), N * ny, JY.cols(), nv);
  check_rows("refs", refs.rows(), 3 * no, refs.cols(), 3);
  if (outputs.size() % 3 || rows.size() % 2) {
    throw std::invalid_argument(
        "outputs, rows: (frame, kind, relative frame) triples and (output, component) pairs expected");
  }
  for (Eigen::Index o = 0; o < no; ++o) {
    if (frames(o) < 0 || frames(o) >= static_cast<long>(model.frames.size())) {
      throw std::invalid_argument("outputs: frame id " + std::to_string(frames(o)) + " out of range");
    }
    if (kinds(o) != 0 && kinds(o) != 1) {
      throw std::invalid_argument("outputs: kind 0 (position) or 1 (orientation) expected");
    }
    if (relative(o) < -1 || relative(o) >= static_cast<long>(model.frames.size())) {
      throw std::invalid_argument("outputs: relative frame id " + std::to_string(relative(o)) +
                                  " out of range");
    }
  }
  for (Eigen::Index r = 0; r < ny; ++r) {
    if (outs(r) < 0 || outs(r) >= no || comps(r) < 0 || comps(r) > 2) {
      throw std::invalid_argument("rows: row " + std::to_string(r) + " out of range");
    }
  }
  Eigen::VectorXd q(nq), v(nv), a(nv);
  pinocchio::Data::Matrix6x J6(6, nv), Jr6(6, nv);
  Eigen::Matrix<double, 3, Eigen::Dynamic> val(3, no);
  std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>> jac(no, Eigen::MatrixXd::Zero(3, nv));
  for (Eigen::Index k = 0; k < N; ++k) {
    q = Q.row(k).transpose();
    v = V.row(k).transpose();
    a = A.row(k).transpose();
    pinocchio::computeRNEADerivatives(model, data, q, v, a);
    data.M.triangularView<Eigen::StrictlyLower>() =
        data.M.transpose().triangularView<Eigen::StrictlyLower>();
    DQ.middleRows(k * nv, nv) = data.dtau_dq;
    DV.middleRows(k * nv, nv) = data.dtau_dv;
    M.middleRows(k * nv, nv) = data.M;
    TAU.row(k) = data.tau.transpose();
    // computeRNEADerivatives leaves the world-frame joint Jacobians in data.J and the
    // joint placements in data.oMi: the frame Jacobians follow from them
    for (Eigen::Index o = 0; o < no; ++o) {
      const auto fid = static_cast<pinocchio::FrameIndex>(frames(o));
      const pinocchio::SE3 &oMf = pinocchio::updateFramePlacement(model, data, fid);
      const pinocchio::ReferenceFrame ref =
          kinds(o) == 0 ? pinocchio::LOCAL_WORLD_ALIGNED : pinocchio::LOCAL;
      J6.setZero();
      pinocchio::getFrameJacobian(model, data, fid, ref, J6);
      if (relative(o) < 0 && kinds(o) == 0) {
        val.col(o) = oMf.translation();
        jac[o] = J6.topRows<3>();
        continue;
      }
      Eigen::Matrix3d R = oMf.rotation();
      Eigen::Matrix<double, 3, Eigen::Dynamic> w = J6.bottomRows<3>();
      if (relative(o) >= 0) {
        const auto rid = static_cast<pinocchio::FrameIndex>(relative(o));
        const pinocchio::SE3 &oMr = pinocchio::updateFramePlacement(model, data, rid);
        Jr6.setZero();
        pinocchio::getFrameJacobian(model, data, rid, ref, Jr6);
        const Eigen::Matrix3d Rr = oMr.rotation();
        if (kinds(o) == 0) {
          // d/dt R_r^T (p_f - p_r) = R_r^T (v_f - v_r) + [p]x R_r^T w_r
          const Eigen::Vector3d p = Rr.transpose() * (oMf.translation() - oMr.translation());
          val.col(o) = p;
          jac[o] = Rr.transpose() * (J6.topRows<3>() - Jr6.topRows<3>()) +
                   pinocchio::skew(p) * (Rr.transpose() * Jr6.bottomRows<3>());
          continue;
        }
        R = Rr.transpose() * R;  // body angular velocity w_f,local - R^T w_r,local
        w -= R.transpose() * Jr6.bottomRows<3>();
      }
      const Eigen::Matrix3d E = refs.middleRows<3>(3 * o).transpose() * R;
      Eigen::Matrix3d Jl;
      pinocchio::Jlog3(E, Jl);
      val.col(o) = pinocchio::log3(E);
      jac[o] = Jl * w;
    }
    for (Eigen::Index r = 0; r < ny; ++r) {
      Y(k, r) = val(comps(r), outs(r));
      JY.row(k * ny + r) = jac[outs(r)].row(comps(r));
    }
  }
}

// Q (N, nq), V and TAU (N, nv): the forward dynamics (ABA) of every row into ACC (N, nv).
void aba(const pinocchio::Model &model, pinocchio::Data &data, const Eigen::Ref<const RowMat> &Q,
         const Eigen::Ref<const RowMat> &V, const Eigen::Ref<const RowMat> &TAU,
         Eigen::Ref<RowMat> ACC) {
  const Eigen::Index nv = model.nv, nq = model.nq, N = Q.rows();
  check_rows("Q", Q.rows(), N, Q.cols(), nq);
  check_rows("V", V.rows(), N, V.cols(), nv);
  check_rows("TAU", TAU.rows(), N, TAU.cols(), nv);
  check_rows("ACC", ACC.rows(), N, ACC.cols(), nv);
  Eigen::VectorXd q(nq), v(nv), tau(nv);
  for (Eigen::Index k = 0; k < N; ++k) {
    q = Q.row(k).transpose();
    v = V.row(k).transpose();
    tau = TAU.row(k).transpose();
    ACC.row(k) = pinocchio::aba(model, data, q, v, tau).transpose();
  }
}

// Q (N, nq), V and TAU (N, nv): Pinocchio's analytic ABA derivatives of every row into
// DQ, DV (N nv, nv; d qdd / dq in tangent coordinates, d qdd / dv) and MINV (N nv, nv; the
// inverse mass matrix, made symmetric: Pinocchio fills its upper triangle).
void aba_derivatives(const pinocchio::Model &model, pinocchio::Data &data,
                     const Eigen::Ref<const RowMat> &Q, const Eigen::Ref<const RowMat> &V,
                     const Eigen::Ref<const RowMat> &TAU, Eigen::Ref<RowMat> DQ,
                     Eigen::Ref<RowMat> DV, Eigen::Ref<RowMat> MINV) {
  const Eigen::Index nv = model.nv, nq = model.nq, N = Q.rows();
  check_rows("Q", Q.rows(), N, Q.cols(), nq);
  check_rows("V", V.rows(), N, V.cols(), nv);
  check_rows("TAU", TAU.rows(), N, TAU.cols(), nv);
  check_rows("DQ", DQ.rows(), N * nv, DQ.cols(), nv);
  check_rows("DV", DV.rows(), N * nv, DV.cols(), nv);
  check_rows("MINV", MINV.rows(), N * nv, MINV.cols(), nv);
  Eigen::VectorXd q(nq), v(nv), tau(nv);
  for (Eigen::Index k = 0; k < N; ++k) {
    q = Q.row(k).transpose();
    v = V.row(k).transpose();
    tau = TAU.row(k).transpose();
    pinocchio::computeABADerivatives(model, data, q, v, tau);
    data.Minv.triangularView<Eigen::StrictlyLower>() =
        data.Minv.transpose().triangularView<Eigen::StrictlyLower>();
    DQ.middleRows(k * nv, nv) = data.ddq_dq;
    DV.middleRows(k * nv, nv) = data.ddq_dv;
    MINV.middleRows(k * nv, nv) = data.Minv;
  }
}

}  // namespace

BOOST_PYTHON_MODULE(nodes_ext) {
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<IdxVec>();
  bp::scope().attr("PINOCCHIO_VERSION") = std::string(FFP_STR(FFP_PINOCCHIO_VERSION));
  bp::def("evaluate_nodes", &evaluate_nodes,
          "RNEA derivatives, torques and world-frame outputs with their Jacobians at every node.");
  bp::def("aba", &aba, "The forward dynamics (ABA) of every row.");
  bp::def("aba_derivatives", &aba_derivatives, "The ABA derivatives of every row.");
  bp::def("band_lu", &ffp::band_lu, "LAPACK's unblocked band LU with partial pivoting, in place.");
  bp::def("band_solve", &ffp::band_solve, "Solves with the band LU's factors, in place.");
  bp::def("basis_reduce", &ffp::basis_reduce, "The basis QP's null-space basis Z and reduced Hessian.");
  bp::def("basis_apply", &ffp::basis_apply, "The basis QP's step and multipliers, with residuals.");
  bp::def("ga_residual", &ffp::ga_residual, "The generalized-alpha residuals of every interval.");
  bp::def("expm_batch", &ffp::expm_batch, "The matrix exponential of a stack of matrices, in place.");
  bp::def("transition_products", &ffp::transition_products, "Normalized running products.");
  bp::def("adjoint_contributions", &ffp::adjoint_contributions, "The estimate's adjoint sweep.");
}
